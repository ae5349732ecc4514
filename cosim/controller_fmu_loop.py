"""The master's loop with a controller FMU (`cosim run --controller-fmu`): measure, step the controller
FMU, set the current, record, step the plant; and the move requests it gets, one value per sample."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from controller.reference import TIME_TOLERANCE, Move, active_move
from cosim import cloop, preroll
from cosim.actuation import ActuationDelay
from cosim.controller_fmu import STATUS_TEXT, ControllerFmu
from cosim.signals import Signals

if TYPE_CHECKING:
    from cosim import fmu as fmu_mod
    from cosim.interrupts import StopRequest
    from cosim.master import Prepared, Progress
    from cosim.pacing import LoopClock, Pacer
    from cosim.recorders import Recorder


@dataclass(frozen=True)
class Requests:
    """The move requests as the controller FMU gets them, one value per sample: which request is
    active (0: none yet; a change is a new request), its target and its motion time (the remaining
    time at the sample it is seen, K* dt as `controller.reference_at` counts it)."""

    index: np.ndarray
    target: np.ndarray
    motion_time: np.ndarray


def requests(moves: Sequence[Move], steps: int, dt: float) -> Requests:
    """`controller.reference_at`'s active move at every sample, as move requests. The active move
    changes only at a sample where a move becomes active (request_time <= t + TIME_TOLERANCE for the
    first time): it is looked up there, the samples up to the next such one have it too."""
    index = np.zeros(steps, dtype=np.int64)
    target = np.zeros(steps)
    motion = np.zeros(steps)
    times = np.arange(steps) * dt  # k * dt, as the loop's t
    seen = [times + TIME_TOLERANCE >= m.request_time for m in moves]
    starts = sorted({int(np.argmax(s)) for s in seen if s.size and s[-1]})
    active: Move | None = None
    number = 0
    for k in starts:
        t = float(times[k])
        latest = active_move(moves, t)
        if latest is not active and latest is not None:
            active, number = latest, number + 1
            k_star = max(0, int(round((latest.request_time + latest.motion_time - t) / dt)))
            index[k:] = number
            target[k:] = float(np.asarray(latest.target, dtype=float).reshape(-1)[0])
            motion[k:] = k_star * dt
    return Requests(index, target, motion)


def loop(
    run: Prepared,
    plant: fmu_mod.Plant,
    ctrl: ControllerFmu,
    recorders: Sequence[Recorder],
    progress: Progress | None,
    stop: StopRequest,
    pacer: Pacer | None,
    clock: LoopClock,
) -> preroll.Hold | None:
    """The master's loop with the controller FMU: measure, control (the FMU), record, step the plant;
    after the hold before t = 0, when the run has one (its outcome returned; None: no hold).
    Without recorders and pacing the samples run in C (`cosim.cloop`: the same calls on the same
    values); else here, lean: plain floats and lists, the arrays bound once. `clock` starts at
    sample 0's control (the FMU's start, or its first step after a hold)."""
    info, a = ctrl.info, run.arrays
    dt, steps = info.dt, run.noise.size
    req = requests(run.moves, steps, dt)
    noise = run.noise.tolist()
    hold, delay = None, ActuationDelay(run.actuation_delay)
    if run.hold is not None:  # the FMU started before t = 0 and servoed at y0: its state carries over
        hold = preroll.hold_controller_fmu(run.hold, ctrl, plant, delay, stop)
        first = plant.read()
        y0 = hold.start_position
    else:
        first = plant.read()
        y0 = first.position + noise[0]
    c_loop = not recorders and pacer is None and cloop.wanted(run) and cloop.fits(run, plant)
    lib = cloop.library() if c_loop else None
    state = cloop.prepare(run, plant, ctrl, (req, first, y0, delay)) if lib is not None else None
    clock.start()
    if run.hold is None:  # sample 0's control, computed in the FMU's initialization mode
        ctrl.start(y0, float(req.target[0]), float(req.motion_time[0]), int(req.index[0]))
    if lib is not None and state is not None:
        cloop.loop(lib, state, plant, ctrl, progress, stop)
        return hold
    step = ctrl.stepper(dt)
    reals, ints = ctrl.reals, ctrl.ints
    no_estimate = info.nd == 0
    y_refs = np.where(req.index > 0, req.target, y0).tolist()
    indices, targets, motions = req.index.tolist(), req.target.tolist(), req.motion_time.tolist()
    times, refs, measured, true, acting = (
        a["t"],
        a["position_ref"],
        a["position_measured"],
        a["position_true"],
        a["disturbance_acting"],
    )
    estimate, horizon, k_star, qps, took, current, computed = (
        a["disturbance_estimate"],
        a["horizon"],
        a["k_star"],
        a["qps"],
        a["controller_time_s"],
        a["current"],
        a["current_computed"],
    )
    delayed = delay if run.actuation_delay else None
    every = max(1, steps // 100)
    timer = time.perf_counter
    for k in range(steps) if pacer is None else pacer.paced(steps):
        if stop.requested:
            raise KeyboardInterrupt
        t = k * dt
        out = first if k == 0 else plant.read()
        y = out.position + noise[k]
        tic = timer()
        step(t, y, indices[k], targets[k], motions[k])
        elapsed = timer() - tic
        u_k = reals[0]
        u = u_k if delayed is None else delayed(u_k)
        plant.set_input(u)
        d_hat = math.nan if no_estimate else reals[1]
        times[k], refs[k], measured[k], true[k], acting[k], estimate[k] = (
            t,
            y_refs[k],
            y,
            out.position,
            out.disturbance,
            d_hat,
        )
        horizon[k], k_star[k], qps[k], took[k], computed[k] = ints[0], ints[1], ints[3], elapsed, u_k
        current[k] = u  # last: a filled `current` marks the sample as done
        if recorders:
            _record(run, ctrl, recorders, t, (y, y_refs[k], u), out, d_hat, elapsed)
        plant.step(dt)
        if progress is not None and (k % every == 0 or k == steps - 1):
            progress(k + 1, steps)
    return hold


def _record(
    run: Prepared,
    ctrl: ControllerFmu,
    recorders: Sequence[Recorder],
    t: float,
    measured: tuple[float, float, float],  # y, y_ref, the current the plant gets
    out: fmu_mod.Outputs,
    d_hat: float,
    elapsed: float,
) -> None:
    reals, ints = ctrl.reals, ctrl.ints
    y, y_ref, u = measured
    u_plan, y_plan = ctrl.plan()
    u_min, u_max = run.current_bounds
    signals = Signals(
        t=t,
        position_ref=y_ref,
        position_measured=y,
        position_true=out.position,
        velocity=out.velocity,
        current=u,
        current_min=u_min,
        current_max=u_max,
        disturbance_acting=out.disturbance,
        disturbance_estimate=d_hat,
        current_target=reals[2],
        horizon=ints[0],
        k_star=ints[1],
        motion_time_remaining=ints[1] * ctrl.info.dt,
        solve_time_s=elapsed,
        qps=ints[3],
        iterations=ints[4],
        status=STATUS_TEXT.get(ints[2], f"status {ints[2]}"),
        plan_position=y_plan,
        plan_current=u_plan,
    )
    for recorder in recorders:
        recorder.sample(t, signals)
