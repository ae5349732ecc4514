"""`--set key=value` overrides, applied to the parsed TOML before it is checked, and the table merge
behind `[controller.by_kind.KIND]`.

Two rules for a key given on the command line (:func:`from_command_line`):

- it wins over the file's `[controller.by_kind.KIND]` tables: `--set controller.n_min=3` sets n_min
  for every controller kind (`--set controller.by_kind.eompc.n_min=3` sets it for one);
- a relative path (`plant.fmu`, `controller.model.file`) is relative to the working directory, not to
  the scenario file's folder (that holds only for paths written in the file).
"""

from __future__ import annotations

import re
from pathlib import Path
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


_PATH_KEY = re.compile(r"plant\.fmu|controller(\.by_kind\.[^.]+)?\.model\.file")


def from_command_line(data: dict[str, Any], keys: list[str]) -> None:
    """Apply the two rules of the module's docstring to the `keys` set on the command line."""
    controller = data.get("controller")
    by_kind = controller.get("by_kind") if isinstance(controller, dict) else None
    for key in keys:
        parts = key.split(".")
        if isinstance(by_kind, dict) and len(parts) > 1 and parts[0] == "controller" and parts[1] != "by_kind":
            for table in by_kind.values():
                _remove(table, parts[1:])
        if _PATH_KEY.fullmatch(key):
            _to_working_dir(data, parts)


def _remove(table: Any, parts: list[str]) -> None:
    for part in parts[:-1]:
        table = table.get(part) if isinstance(table, dict) else None
    if isinstance(table, dict):
        table.pop(parts[-1], None)


def _to_working_dir(data: dict[str, Any], parts: list[str]) -> None:
    node: Any = data
    for part in parts[:-1]:
        node = node.get(part) if isinstance(node, dict) else None
    value = node.get(parts[-1]) if isinstance(node, dict) else None
    if isinstance(node, dict) and isinstance(value, str) and value and not value.startswith("builtin:"):
        path = Path(value).expanduser()
        node[parts[-1]] = str(path if path.is_absolute() else Path.cwd() / path)
