"""The figures of one run, computed after the loop from the arrays it filled.

Definitions (also in the README):
- energy: sum over the run of u_k^2 [A^2], Table I's E_loss / (Ts c);
- error: reference minus position; `rms_error_m` is the RMS of the measured error (reference minus
  the noisy measurement) over the last `rms_window` seconds, the figure the paper reports at the
  noise level (0.5 um); `rms_error_true_m` the same for the true position (as plotted in Fig. 4(d));
- controller time: the wall time of each `controller.step` call, as the master measures it;
- per move: the error at the requested arrival time (request + motion time), the settling time (from
  the request until |true error| stays inside `settle_band`), and for the EOMPC controllers the motion
  time achieved: the requested one, unless at some sample the horizon had to be longer than
  max(K*, N_min) (the request was too short: the move became time-optimal); then the latest arrival
  t + N dt planned at such a sample. (The last N_min - 1 samples of every move plan past the arrival
  by construction, docs/conventions.md §5, and with `n_min_moving` its last n_min_moving - 1; that is
  not a longer motion.)
- the servo hold before t = 0 (`settle_before`, `cosim.preroll`) counts in none of these; the summary
  gives its length, the disturbance estimate at its end and how far the carriage moved during it;
- real-time factor: the run's simulated seconds per wall second of its loop (`wall_time_s`, from the
  start of sample 0 to the end of the last: `cosim.pacing.LoopClock`). The set-up before sample 0
  (opening the FMUs, the servo hold, the C loop's struct) is in neither: the figure is the stepping
  loop's rate, the same for a 2.5 s run and a 25 s one.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.jsonsafe import json_safe

if TYPE_CHECKING:
    from controller.reference import Move
    from cosim.preroll import Hold


@dataclass(frozen=True)
class MoveSummary:
    request_time_s: float
    target_m: float
    motion_time_s: float  # requested
    arrival_time_s: float  # requested: request + motion time
    error_at_arrival_m: float | None  # None when the run ended before the arrival time
    settling_time_s: float | None  # None when it never settled inside the band
    planned_motion_time_s: float | None  # EOMPC controllers only
    time_optimal: bool  # the requested time was too short: the controller moved as fast as it could


@dataclass(frozen=True)
class Timing:
    median: float
    p99: float
    max: float

    @staticmethod
    def of(samples: np.ndarray) -> Timing:
        if samples.size == 0:
            return Timing(math.nan, math.nan, math.nan)
        return Timing(float(np.median(samples)), float(np.percentile(samples, 99)), float(np.max(samples)))


@dataclass(frozen=True)
class RunSummary:
    scenario: str
    controller: str
    fmu: str
    dt: float
    steps: int
    simulated_time_s: float
    energy_A2: float
    rms_error_m: float
    rms_error_true_m: float
    max_abs_current_A: float
    moves: list[MoveSummary]
    final_disturbance_estimate_A: float | None
    final_disturbance_acting_A: float | None
    controller_time_s: Timing
    qps_per_step: float
    max_qps_per_step: int
    real_time_factor: float
    wall_time_s: float
    deadline_misses: int | None = None  # with --realtime: samples whose work ended after their deadline
    status: str = "ok"  # "ok" or "failed"
    error: str | None = None
    logs: dict[str, str | None] = field(default_factory=lambda: {"rrd": None, "mcap": None, "summary": None})
    controller_fmu: str | None = None  # the controller FMU that ran in place of the Python controller
    actuation_delay: int = 0  # samples between a computed current and the plant's (--actuation-delay)
    settle_before_s: float = 0.0  # the servo hold before t = 0 (the scenario's settle_before)
    settle_disturbance_caught_A: float | None = None  # measured in the hold's first sample (None: nothing caught)
    settle_disturbance_estimate_A: float | None = None  # the estimate at the hold's end (None: no hold or no estimate)
    settle_motion_m: float | None = None  # max |true position - its value at the hold's start| during the hold

    def to_dict(self) -> dict[str, Any]:
        result = json_safe(asdict(self))
        assert isinstance(result, dict)
        return result

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    def write_json(self, path: Path) -> None:
        path.write_text(self.to_json() + "\n", encoding="utf-8")


@dataclass(frozen=True)
class SummaryInputs:
    """What the summary of a run needs besides its arrays, known before the run starts."""

    scenario: str
    controller: str
    fmu: str
    dt: float
    n_min: int  # the EOMPC controllers' N_min: plans of max(K*, N_min) samples are no longer motion
    moves: Sequence[Move]  # as the controller got them
    settle_band: float  # [summary] of the scenario
    rms_window: float
    logs: dict[str, str | None] = field(default_factory=lambda: {"rrd": None, "mcap": None, "summary": None})
    controller_fmu: str | None = None  # the controller FMU of `cosim run --controller-fmu`
    actuation_delay: int = 0  # `cosim run --actuation-delay`
    settle_before: float = 0.0  # the scenario's servo hold before t = 0 [s]
    n_min_moving: int | None = None  # their N_min while a move is active (K* > 0); None: n_min


def summarize(
    inputs: SummaryInputs,
    arrays: dict[str, np.ndarray],
    *,
    steps: int,
    wall_time_s: float,
    error: str | None = None,
    deadline_misses: int | None = None,
    hold: Hold | None = None,
) -> RunSummary:
    """The summary of the first `steps` samples of a run (fewer than planned when it failed, with the
    `error` that stopped it); `hold`: what the servo hold before t = 0 left (None: none, or it did not
    end)."""
    a = {k: v[:steps] for k, v in arrays.items()}
    u = a["current"]
    err_true = a["position_ref"] - a["position_true"]
    err_meas = a["position_ref"] - a["position_measured"]
    window = a["t"] >= (a["t"][-1] - inputs.rms_window + inputs.dt / 2) if steps else np.zeros(0, bool)
    moves = [_move_summary(inputs, i, a, err_true) for i in range(len(inputs.moves))]
    d_hat, d_act = a["disturbance_estimate"], a["disturbance_acting"]
    sim = steps * inputs.dt
    return RunSummary(
        scenario=inputs.scenario,
        controller=inputs.controller,
        fmu=inputs.fmu,
        dt=inputs.dt,
        steps=steps,
        simulated_time_s=sim,
        energy_A2=float(np.sum(u * u)),
        rms_error_m=_rms(err_meas[window]),
        rms_error_true_m=_rms(err_true[window]),
        max_abs_current_A=float(np.max(np.abs(u))) if steps else math.nan,
        moves=moves,
        final_disturbance_estimate_A=float(d_hat[-1]) if steps else None,
        final_disturbance_acting_A=float(d_act[-1]) if steps else None,
        controller_time_s=Timing.of(a["controller_time_s"]),
        qps_per_step=float(np.mean(a["qps"])) if steps else math.nan,
        max_qps_per_step=int(np.max(a["qps"])) if steps else 0,
        real_time_factor=sim / wall_time_s if wall_time_s > 0 else math.inf,
        wall_time_s=wall_time_s,
        deadline_misses=deadline_misses,
        status="ok" if error is None else "failed",
        error=error,
        logs=dict(inputs.logs),
        controller_fmu=inputs.controller_fmu,
        actuation_delay=inputs.actuation_delay,
        settle_before_s=inputs.settle_before,
        settle_disturbance_caught_A=_finite(hold.caught) if hold is not None else None,
        settle_disturbance_estimate_A=_finite(hold.disturbance_estimate) if hold is not None else None,
        settle_motion_m=hold.motion if hold is not None else None,
    )


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _move_summary(inputs: SummaryInputs, i: int, a: dict[str, np.ndarray], err_true: np.ndarray) -> MoveSummary:
    """Move `i` of the run, over the samples from its request to the next one's."""
    moves, dt, t, steps = inputs.moves, inputs.dt, a["t"], err_true.size
    move = moves[i]
    end = moves[i + 1].request_time if i + 1 < len(moves) else math.inf
    inside = (t >= move.request_time - 1e-9) & (t < end - 1e-9)
    arrival = move.request_time + move.motion_time
    k_arr = int(round(arrival / dt))
    at_arrival = float(err_true[k_arr]) if k_arr < steps and arrival < end else None
    settled = None
    idx = np.flatnonzero(inside)
    if idx.size:
        outside = np.flatnonzero(np.abs(err_true[idx]) > inputs.settle_band)
        if outside.size == 0:
            settled = 0.0
        elif outside[-1] + 1 < idx.size:
            settled = float(t[idx[outside[-1] + 1]] - move.request_time)
    planned, time_optimal = None, False
    if inputs.controller != "offset-free-mpc" and idx.size:  # the EOMPC controllers plan a motion time
        n, k_star = a["horizon"][idx], a["k_star"][idx]
        moving = inputs.n_min if inputs.n_min_moving is None else inputs.n_min_moving
        lowest = np.where(k_star > 0, moving, inputs.n_min)
        extended = n > np.maximum(k_star, lowest)  # the requested time could not be met from here
        time_optimal = bool(extended.any())
        planned = move.motion_time
        if time_optimal:
            planned = max(planned, float(np.max(t[idx][extended] + n[extended] * dt) - move.request_time))
    return MoveSummary(
        move.request_time, float(move.target), move.motion_time, arrival, at_arrival, settled, planned, time_optimal
    )


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan
