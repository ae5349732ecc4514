"""The grid of a sweep: its axes (the `--vary` items) and its runs, each scenario loaded and checked.

An axis is `key=start:stop:step` (stop included; the points are computed in decimal, so 0.15:1.0:0.05
gives exactly the 18 numbers 0.15, 0.2, ..., 1.0) or `key=v1,v2,...` (read by `cosim.tomlio.parse_list`:
TOML values, a bare word is a string, a comma inside quotes or brackets is part of its value). Seed i
of K sets `noise.seed=i` (i = 1..K). Every grid point's scenario is loaded before the first run starts,
so a bad key or value fails at once with its ScenarioError.

A grid holds at most ``MAX_RUNS`` runs (points x seeds x controllers), counted before anything is built:
a larger study is several sweeps, each with its own `--out`.

A run's id is a stable hash of its overrides, seed and controller: the same grid point has the same id
in every sweep, which is what lets a sweep resume.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

from cosim import scenario as scenario_mod
from cosim.scenario import KINDS, Scenario, ScenarioError
from cosim.sweep.errors import SweepError
from cosim.tomlio import dumps_value, parse_list, parse_value

MAX_RUNS = 10_000
"""Most runs of one sweep (each is loaded and checked before the first run starts)."""


@dataclass(frozen=True)
class Axis:
    key: str  # dotted scenario key, e.g. moves.0.motion_time
    values: tuple[Any, ...]  # TOML values (int, float, str, bool, list)


@dataclass(frozen=True)
class Run:
    run_id: str
    varied: dict[str, Any]  # the grid point: value by key
    seed: int  # the noise seed of the run's scenario
    controller: str
    overrides: tuple[str, ...]  # applied to the base scenario, in order
    scenario: Scenario  # loaded and validated


def parse_vary(item: str) -> Axis:
    """`key=start:stop:step` or `key=v1,v2,...` as an axis of the grid."""
    key, sep, raw = item.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key or not raw:
        raise SweepError(
            f"bad --vary {item!r}: expected key=start:stop:step or key=v1,v2,... "
            f"for example moves.0.motion_time=0.15:1.0:0.05"
        )
    parts = raw.split(":")
    numbers = _numbers(parts) if len(parts) > 1 else None
    if numbers is None:
        return Axis(key, tuple(parse_list(raw)))
    if len(parts) != 3:
        raise SweepError(f"bad --vary {item!r}: a range is start:stop:step, found {len(parts)} numbers")
    return Axis(key, _range(item, parts, numbers))


def _numbers(texts: list[str]) -> list[Decimal] | None:
    """Each text as the exact decimal it writes, or None if one of them is no finite TOML number."""
    numbers = []
    for text in texts:
        value = parse_value(text)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return None
        try:
            numbers.append(Decimal(text.strip().replace("_", "")))
        except InvalidOperation:  # a TOML number Decimal does not read, such as 0x10
            return None
    return numbers


def _range(item: str, texts: list[str], numbers: list[Decimal]) -> tuple[Any, ...]:
    start, stop, step = numbers
    if step == 0 or (stop - start) * step < 0:
        raise SweepError(
            f"bad --vary {item!r}: the step {texts[2].strip()} does not lead from "
            f"{texts[0].strip()} to {texts[1].strip()}"
        )
    # Decimal arithmetic is exact on the numbers as written; the tolerance keeps a stop that is a
    # whole number of steps away (to 1e-9 of a step) inside the range.
    count = int((stop - start) / step + Decimal("1e-9")) + 1
    if count > MAX_RUNS:
        raise SweepError(f"bad --vary {item!r}: {count} points, more than a sweep's {MAX_RUNS} runs; use a larger step")
    integers = all(re.fullmatch(r"[+-]?[0-9_]+", t.strip()) for t in texts)
    points = (start + i * step for i in range(count))
    return tuple(int(p) if integers else float(p) for p in points)


def run_id(overrides: dict[str, Any], seed: int | None, controller: str) -> str:
    """A stable id of one run: the same overrides, seed and controller give the same id anywhere."""
    text = json.dumps({"set": overrides, "seed": seed, "controller": controller}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def grid(
    scenario: str | Path,
    vary: Sequence[str],
    *,
    seeds: int | None = None,
    controllers: Sequence[str] | None = None,
    overrides: Sequence[str] = (),
) -> tuple[list[Axis], list[Run]]:
    """The runs of a sweep, each scenario loaded (and so validated), in a fixed order: controller,
    then the axes in the order given (the last one fastest), then the seed."""
    axes = _axes(vary)
    fixed = fixed_values(overrides)
    _check_seeds(seeds, [a.key for a in axes], fixed)
    kinds = _kinds(scenario_mod.load(scenario, list(overrides)), controllers)
    _check_size(axes, seeds or 1, len(kinds))
    seed_values: list[int | None] = list(range(1, seeds + 1)) if seeds is not None else [None]
    runs, seen = [], set()
    for kind, varied, seed in itertools.product(kinds, _points(axes), seed_values):
        rid = run_id({**fixed, **varied}, seed, kind)
        if rid in seen:
            continue  # a list that repeats a value
        seen.add(rid)
        items = [*overrides, *(f"{k}={dumps_value(v)}" for k, v in varied.items())]
        if seed is not None:
            items.append(f"noise.seed={seed}")
        s = scenario_mod.load(scenario, items)
        runs.append(Run(rid, varied, s.noise.seed, kind, tuple(items), s))
    return axes, runs


def _axes(vary: Sequence[str]) -> list[Axis]:
    axes = [parse_vary(item) for item in vary]
    keys = [a.key for a in axes]
    twice = sorted(k for k in set(keys) if keys.count(k) > 1)
    if twice:
        raise SweepError(f"--vary names a key twice: {', '.join(twice)}")
    return axes


def _check_size(axes: list[Axis], seeds: int, kinds: int) -> None:
    points = math.prod(len(a.values) for a in axes)
    if points * seeds * kinds > MAX_RUNS:
        raise SweepError(
            f"the grid has {points} points x {seeds} seeds x {kinds} controllers = {points * seeds * kinds} runs, "
            f"more than a sweep's {MAX_RUNS}; use fewer values or seeds, or several sweeps with an --out each"
        )


def fixed_values(overrides: Sequence[str]) -> dict[str, Any]:
    """The `--set` items as values by key, read as the scenario reads them (for the run ids)."""
    fixed: dict[str, Any] = {}
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ScenarioError(f"bad --set {item!r}: expected key=value, for example plant.parameters.mass=5.5")
        fixed[key.strip()] = parse_value(raw)
    return fixed


def _check_seeds(seeds: int | None, keys: list[str], fixed: dict[str, Any]) -> None:
    if seeds is None:
        return
    if seeds < 1:
        raise SweepError(f"--seeds: expected at least 1, found {seeds}")
    if "noise.seed" in keys or "noise.seed" in fixed:
        raise SweepError("--seeds sets noise.seed; do not also vary or set it")


def _kinds(base: Scenario, controllers: Sequence[str] | None) -> list[str]:
    kinds = list(controllers) if controllers else [base.controller.kind]
    for kind in kinds:
        if kind not in KINDS:
            raise ScenarioError(f"unknown controller kind {kind!r}, expected one of {', '.join(KINDS)}")
    return kinds


def _points(axes: list[Axis]) -> Iterator[dict[str, Any]]:
    """The grid points, value by key, the last axis fastest."""
    for point in itertools.product(*(a.values for a in axes)):
        yield dict(zip((a.key for a in axes), point, strict=True))
