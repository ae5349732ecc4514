"""The range of every scenario value, checked at load, so that a run never fails later on a value
the scenario accepted (an infinite duration, a negative seed, a horizon that fills the memory).

The rules (each error names the key and its line, or "from --set"):

- every number is finite, except the bounds u_min, u_max, y_min, y_max (an infinite bound is no bound);
- duration > 0, settle_before >= 0, and together at most ``MAX_SAMPLES`` samples of the controller's
  sample time (one simulated hour at 10 ms is 360 000 samples); every array of the run is this long;
- controller.n_max (and every by_kind n_max) at most ``MAX_HORIZON`` samples: the controller's
  matrices grow with its square and more (300 samples take 1.2 GB and 15 s to build);
- noise.std in [0, 1] m, noise.seed >= 0;
- summary.settle_band > 0 m, summary.rms_window > 0 s;
- moves: request times >= 0 in increasing order, motion times >= 0;
- plant.fmu: "builtin:NAME" of a plant in models/ (linear_motor, flexible_axis), or a path (not empty);
- name: 1 to 64 letters, digits, '.', '_' or '-', not starting with '.' or '-' (it names the log
  files: no folders, nothing outside the logs folder).

The checks across keys (whole samples, targets inside the bounds) are in :mod:`cosim.scenario`.
"""

from __future__ import annotations

import cmath
import re
from dataclasses import fields, is_dataclass
from typing import Any

from cosim.scenario_schema import Scenario
from cosim.scenario_toml import Source

__all__ = ["MAX_SAMPLES", "MAX_HORIZON", "MAX_NOISE_STD", "NAME_RULE", "check_ranges", "check_horizon"]

MAX_SAMPLES = 1_000_000
"""Most samples of one run (duration / dt): about 2.8 simulated hours at 10 ms."""
MAX_HORIZON = 200
"""Largest controller horizon n_max, in samples (the paper uses 80)."""
MAX_NOISE_STD = 1.0
"""Largest measurement noise standard deviation [m]."""
NAME_RULE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,63}")
NAME_TEXT = "1 to 64 letters, digits, '.', '_' or '-', not starting with '.' or '-' (it names the log files)"

_INFINITE_OK = {"u_min", "u_max", "y_min", "y_max"}


def check_ranges(s: Scenario, src: Source) -> None:
    """Every value of `s` in its range (see the module's docstring); the first that is not raises."""

    def fail(path: str, message: str) -> None:
        raise src.error(tuple(path.split(".")), message)

    if not NAME_RULE.fullmatch(s.name):
        fail("name", f"expected {NAME_TEXT}, found {s.name!r}")
    _check_plant(s, src)
    _check_finite(s, (), src)
    if not s.duration > 0:
        fail("duration", f"expected a positive run length in seconds, found {s.duration}")
    if not s.settle_before >= 0:
        fail("settle_before", f"expected a hold time >= 0 s before t = 0 (0: none), found {s.settle_before}")
    if not 0 <= s.noise.std <= MAX_NOISE_STD:
        fail("noise.std", f"expected a standard deviation in [0, {MAX_NOISE_STD:g}] m, found {s.noise.std}")
    if s.noise.seed < 0:
        fail("noise.seed", f"expected a seed >= 0, found {s.noise.seed}")
    if not s.summary.settle_band > 0:
        fail("summary.settle_band", f"expected a band > 0 m, found {s.summary.settle_band}")
    if not s.summary.rms_window > 0:
        fail("summary.rms_window", f"expected a window > 0 s, found {s.summary.rms_window}")
    previous = -float("inf")
    for i, move in enumerate(s.moves):
        if move.motion_time < 0:
            fail(f"moves.{i}.motion_time", f"expected a motion time >= 0, found {move.motion_time}")
        if move.time < 0 or move.time < previous:
            fail(f"moves.{i}.time", f"expected request times >= 0 in increasing order, found {move.time}")
        previous = move.time
    for kind, c in (("", s.controller), *s.tuned.items()):
        path = ("controller", "by_kind", kind) if kind else ("controller",)
        _check_finite(c, path, src)
        if c.settings.n_max > MAX_HORIZON:
            raise src.error(
                (*path, "n_max"), f"expected a horizon of at most {MAX_HORIZON} samples, found {c.settings.n_max}"
            )


def _check_plant(s: Scenario, src: Source) -> None:
    from models import PLANTS

    builtin = s.builtin_plant
    if builtin is not None and builtin not in PLANTS:
        names = ", ".join(f"builtin:{p}" for p in PLANTS)
        raise src.error(("plant", "fmu"), f"unknown built-in plant {builtin!r}, expected one of {names} or an FMU path")
    if not s.plant.fmu.strip():
        raise src.error(("plant", "fmu"), "expected builtin:NAME or the path of an .fmu file, found ''")


def check_horizon(s: Scenario, dt: float, src: Source) -> None:
    """The run's length in samples of `dt`, with the hold before it, is bounded (checked before any
    array is allocated)."""
    samples = (s.duration + s.settle_before) / dt
    if samples > MAX_SAMPLES:
        key = "settle_before" if s.settle_before > s.duration else "duration"
        raise src.error(
            (key,),
            f"expected at most {MAX_SAMPLES} samples of {dt:g} s ({MAX_SAMPLES * dt:g} s), "
            f"found {s.duration + s.settle_before:g} s{' with settle_before' if s.settle_before else ''} "
            f"({samples:.3g} samples)",
        )


def _check_finite(value: Any, path: tuple[str, ...], src: Source) -> None:
    """Every number in `value` (a dataclass of the schema, and what it holds) is finite."""
    if is_dataclass(value) and not isinstance(value, type):
        for f in fields(value):
            if f.metadata.get("filled_by_loader") or f.name == "by_kind":
                continue  # the loader's own fields; the per-kind controllers are checked on their own
            inner = path if f.metadata.get("inline") else (*path, f.name)
            if f.name not in _INFINITE_OK:
                _check_finite(getattr(value, f.name), inner, src)
            else:
                _check_no_nan(getattr(value, f.name), inner, src)
    elif isinstance(value, dict):
        for key, item in value.items():
            _check_finite(item, (*path, str(key)), src)
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            _check_finite(item, (*path, str(i)), src)
    elif isinstance(value, (int, float, complex)) and not isinstance(value, bool) and not cmath.isfinite(value):
        raise src.error(path, f"expected a finite number, found {value}")


def _check_no_nan(value: Any, path: tuple[str, ...], src: Source) -> None:
    """A bound: a number (an infinite one is no bound) or numbers, none of them NaN."""
    if isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            _check_no_nan(item, (*path, str(i)), src)
    elif isinstance(value, float) and value != value:
        raise src.error(path, f"expected a number, found {value}")
