"""What the master hands to every recorder at each control sample.

One `Signals` per sample, at simulated time `t`: the measurement taken at `t` and the current applied
over [t, t + dt). Scalars are plain floats (SISO axis: one current, one position); a signal the plant
or controller does not have is NaN (for example `velocity` when the FMU has no velocity output,
`disturbance_estimate` for EOMPC). The plans are the controller's predictions at this sample:
`plan_position[k]` and `plan_current[k]` belong to time `t + k * dt`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True)
class RunInfo:
    """Fixed facts of one run, written once at the start of every log."""

    scenario: str
    controller: str
    dt: float
    fmu: str
    n_max: int
    scenario_toml: str = ""


@dataclass(frozen=True, slots=True)
class Signals:
    """One control sample, in SI units (m, m/s, A, s)."""

    t: float
    position_ref: float
    position_measured: float
    position_true: float
    velocity: float
    current: float
    current_min: float
    current_max: float
    disturbance_acting: float
    disturbance_estimate: float
    current_target: float
    horizon: int
    k_star: int
    motion_time_remaining: float
    solve_time_s: float
    qps: int
    iterations: int
    status: str
    plan_position: np.ndarray = field(default_factory=lambda: np.empty(0))
    plan_current: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def error(self) -> float:
        """Output error of the true position, reference minus position (m)."""
        return self.position_ref - self.position_true

    @property
    def error_measured(self) -> float:
        """Output error as the controller sees it, reference minus measurement (m)."""
        return self.position_ref - self.position_measured


# The scalar fields, in a fixed order: recorders write them, readers return them by these names.
SCALAR_FIELDS: tuple[str, ...] = tuple(
    name for name in Signals.__dataclass_fields__ if name not in ("plan_position", "plan_current", "status")
)


RUN_ARRAYS = (
    "t",
    "position_ref",
    "position_measured",
    "position_true",
    "current",
    "current_computed",
    "disturbance_acting",
    "disturbance_estimate",
    "horizon",
    "k_star",
    "qps",
    "controller_time_s",
)
"""The per-sample arrays of a run (``RunResult.arrays``), by name: filled by the Python and the C loop."""
