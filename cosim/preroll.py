"""The servo hold before t = 0 (the scenario's `settle_before`): the master runs the plant and the
controller for that time with the reference at the measured start position and no move, as a real
axis is servoing and settled before a move is commanded; the run proper then starts at t = 0 with
the plant's and the controller's state carried over (the FMU is not reset: it started at
t = -settle_before, so its time is the scenario's). A plant that already carries a disturbance at
rest (the `paper` plant's +0.35 A) is caught during the hold, not during the first samples of the run.

Nothing of the hold is logged or counted in the run's figures (energy, RMS, moves); the summary says
its length, the disturbance estimate at its end and how far the carriage moved during it. Its
measurement noise is drawn after the run's from the same seed, so the run's noise is the same with
or without a hold. The hold is not paced by `--realtime` and not counted by `progress`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

import controller as ctl

if TYPE_CHECKING:
    from cosim import fmu as fmu_mod
    from cosim.actuation import ActuationDelay
    from cosim.controller_fmu import ControllerFmu
    from cosim.interrupts import StopRequest

__all__ = ["Hold", "hold_controller", "hold_controller_fmu", "hold_noise"]


@dataclass(frozen=True)
class Hold:
    """What the hold before t = 0 left for the run."""

    seconds: float  # its length
    start_position: float  # the measured position the controller holds (the reference until the first move) [m]
    disturbance_estimate: float  # the controller's at the end of the hold [A]; NaN: it has none
    motion: float  # max |true position - true position at the hold's start| during the hold [m]


def hold_noise(seed: int, std: float, steps: int, held: int) -> np.ndarray:
    """The measurement noise of the hold's `held` samples: drawn after the run's `steps` from the same
    seed (the run's own noise is the same with or without a hold)."""
    rng = np.random.default_rng(seed)
    rng.normal(0.0, std, steps)
    return rng.normal(0.0, std, held)


def hold_controller(
    noise: np.ndarray,
    controller: ctl.Controller,
    plant: fmu_mod.Plant,
    delayed: ActuationDelay,
    stop: StopRequest,
) -> Hold:
    """The hold with the Python controller, reset at the first measured position (one sample per
    value of `noise`); the plant then stands at t = 0, `delayed` holds the currents still on their way."""
    dt = controller.dt
    first = plant.read()
    y0 = first.position + float(noise[0])
    controller.reset(y0)
    reference = ctl.reference_at((), 0.0, dt, y0)  # no move: hold y0
    out, moved, d_hat = first, 0.0, math.nan
    for k in range(noise.size):
        if stop.requested:
            raise KeyboardInterrupt
        if k:
            out = plant.read()
        moved = max(moved, abs(out.position - first.position))
        step = controller.step(out.position + float(noise[k]), reference)
        plant.set_input(delayed(float(step.u[0])))
        plant.step(dt)
        d_hat = float(step.d_hat[0]) if step.d_hat.size else math.nan
    return Hold(noise.size * dt, y0, d_hat, _moved(plant, first.position, moved))


def hold_controller_fmu(
    noise: np.ndarray,
    ctrl: ControllerFmu,
    plant: fmu_mod.Plant,
    delayed: ActuationDelay,
    stop: StopRequest,
) -> Hold:
    """The hold with the controller FMU, started at t = -hold with no move request (it holds y0)."""
    dt, samples = ctrl.info.dt, noise.size
    first = plant.read()
    y0 = first.position + float(noise[0])
    ctrl.start(y0, 0.0, 0.0, 0, start_time=-samples * dt)
    step, reals = ctrl.stepper(dt), ctrl.reals
    out, moved = first, 0.0
    for k in range(samples):
        if stop.requested:
            raise KeyboardInterrupt
        if k:
            out = plant.read()
        moved = max(moved, abs(out.position - first.position))
        step((k - samples) * dt, out.position + float(noise[k]), 0, 0.0, 0.0)
        plant.set_input(delayed(reals[0]))
        plant.step(dt)
    d_hat = math.nan if ctrl.info.nd == 0 else float(reals[1])
    return Hold(samples * dt, y0, d_hat, _moved(plant, first.position, moved))


def _moved(plant: fmu_mod.Plant, start: float, moved: float) -> float:
    """`moved` including the position at t = 0, where the hold leaves the plant."""
    return max(moved, abs(plant.read().position - start))
