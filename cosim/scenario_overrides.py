"""`--set key=value` overrides, applied to the parsed TOML before it is checked, and the table merge
behind `[controller.by_kind.KIND]`."""

from __future__ import annotations

import re
from typing import Any

from cosim.scenario_toml import ScenarioError
from cosim.tomlio import parse_value


def apply_override(data: dict[str, Any], item: str) -> None:
    """Apply `a.b.c=value` (value in TOML syntax; a bare word is taken as a string)."""
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key or not re.fullmatch(r"[A-Za-z0-9_.\-]+", key):
        raise ScenarioError(f"bad --set {item!r}: expected key=value, for example plant.parameters.mass=5.5")
    value = parse_value(raw)
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = node[_index(node, part, ".".join(parts[: i + 1]), item)]
            continue
        node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            raise ScenarioError(f"bad --set {item!r}: {'.'.join(parts[: i + 1])} is not a table")
    last = parts[-1]
    if isinstance(node, list):
        node[_index(node, last, key, item)] = value
    else:
        node[last] = value


def overridden_keys(overrides: list[str] | tuple[str, ...]) -> list[str]:
    return [item.partition("=")[0].strip() for item in overrides]


def _index(node: list[Any], part: str, key: str, item: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise ScenarioError(f"bad --set {item!r}: {key} needs an index below {len(node)}")
    return int(part)


def merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """`base` with the keys of `top` on top, sub-tables merged key by key."""
    out = dict(base)
    for key, value in top.items():
        out[key] = merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out
