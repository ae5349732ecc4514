"""The servo hold before t = 0 (the scenario's `settle_before`): the master runs the plant and the
controller for that time with no move, as a real axis is servoing and settled before a move is
commanded; the run proper then starts at t = 0 with the plant's and the controller's state carried
over (the FMU is not reset: it started at t = -settle_before, so its time is the scenario's).

A plant that already carries a disturbance at rest (the `paper` plant's +0.35 A) is caught, not
fought: a controller that starts at d-hat = 0 and u = 0 lets the carriage run off while its estimate
climbs, and on the `paper` plant offset-free MPC then comes back by more than the plant's 1 mm
direction hysteresis, flips the friction and keeps a mm limit cycle. So a controller with a
disturbance estimate engages as a drive does that measures what pushes the carriage first:

1. one sample at zero current: the carriage's first motion y1 - y0 is (C Bd + Cd) d on the
   controller's own model (the scenario's [controller.model] and bd/cd), so d0 = pinv(C Bd + Cd)
   (y1 - y0); a motion within five noise standard deviations is no disturbance (nothing to catch);
2. the estimate is initialised to d0 through the controller's own interface: the controller servos
   its model carrying d0 (a linear model: no friction flips) for the hold's length, at rest at y1,
   while the plant waits (no plant time passes; the controller FMU's clock runs before the hold);
3. the controller servos the plant at the position it engaged at (y1) for the rest of the hold.

A controller without an estimate (EOMPC) servos from the hold's first sample at y0. The position held
is the reference of the run until its first move.

Nothing of the hold is logged or counted in the run's figures (energy, RMS, moves); the summary says
its length, the disturbance caught, the estimate at its end and how far the carriage moved during
it. Its measurement noise is drawn after the run's from the same seed, so the run's noise is the same
with or without a hold. The hold is not paced by `--realtime` and not counted by `progress`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

import controller as ctl

if TYPE_CHECKING:
    from cosim import fmu as fmu_mod
    from cosim.actuation import ActuationDelay
    from cosim.controller_fmu import ControllerFmu
    from cosim.interrupts import StopRequest
    from cosim.scenario import ControllerSpec

__all__ = ["CATCH_NOISE_STDS", "Hold", "HoldPlan", "Model", "hold_controller", "hold_controller_fmu", "plan"]

CATCH_NOISE_STDS = 5.0
"""A first-sample motion above this many standard deviations of its noise (two measurements) is a
disturbance to catch."""


@dataclass(frozen=True)
class Hold:
    """What the hold before t = 0 left for the run."""

    seconds: float  # its length
    start_position: float  # the measured position the controller holds (the reference until the first move) [m]
    disturbance_estimate: float  # the controller's at the end of the hold [A]; NaN: it has none
    motion: float  # max |true position - true position at the hold's start| during the hold [m]
    caught: float  # the disturbance measured in its first sample [A]; NaN: none caught


@dataclass(frozen=True)
class Model:
    """The controller's model as the hold sees it: x+ = A x + B u + Bd d, y = C x + Cd d, the input
    `delay` samples in flight (the scenario's controller.input_delay)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    delay: int = 0

    @staticmethod
    def of(spec: ControllerSpec) -> Model:
        from controller.model import as_matrix  # read as the controller reads them (checked at load)

        m, s = spec.model.lti(), spec.settings
        bd = as_matrix("bd", m.B if s.bd is None else s.bd, (m.n, None))
        cd = as_matrix("cd", np.zeros((m.p, bd.shape[1])) if s.cd is None else s.cd, (m.p, bd.shape[1]))
        return Model(m.A, m.B, m.C, bd, cd, int(s.input_delay))

    def first_sample(self, moved: float) -> np.ndarray:
        """The disturbance that moves the carriage at rest by `moved` in one sample at zero current."""
        return np.asarray(np.linalg.pinv(self.C @ self.Bd + self.Cd) @ np.atleast_1d(moved), dtype=float)

    def at_rest(self, y: float) -> np.ndarray:
        """A state at rest ((A - I) x = 0) with output C x = y (least squares)."""
        n = self.A.shape[0]
        lhs = np.vstack([self.A - np.eye(n), self.C])
        rest = np.linalg.lstsq(lhs, np.concatenate([np.zeros(n), np.atleast_1d(y)]), rcond=None)[0]
        return np.asarray(rest, dtype=float)


@dataclass(frozen=True)
class HoldPlan:
    """The hold of a run, prepared before it: its measurement noise (one value per sample; its size is
    the hold's length), the controller's model and the first-sample motion that counts as a push."""

    noise: np.ndarray
    dt: float
    model: Model
    threshold: float  # [m]


def plan(spec: ControllerSpec, seed: int, std: float, steps: int, held: int) -> HoldPlan:
    """The hold of `held` samples before a run of `steps`: its noise drawn after the run's from the
    same seed (the run's own noise is the same with or without a hold)."""
    rng = np.random.default_rng(seed)
    rng.normal(0.0, std, steps)
    threshold = max(CATCH_NOISE_STDS * math.sqrt(2.0) * std, 1e-12)
    return HoldPlan(rng.normal(0.0, std, held), spec.model.lti().dt, Model.of(spec), threshold)


class _Servo(Protocol):
    """A controller as the hold drives it: reset at rest at y (its next call at that time), then one
    sample per call, returning the current; the estimate after the last call."""

    has_estimate: bool

    def start(self, y: float, sample: int) -> None: ...

    def __call__(self, y: float) -> float: ...

    def estimate(self) -> float: ...


def _hold(servo: _Servo, p: HoldPlan, plant: fmu_mod.Plant, delayed: ActuationDelay, stop: StopRequest) -> Hold:
    noise, dt, samples = p.noise, p.dt, p.noise.size
    first = plant.read()
    y0, caught, begin = first.position + float(noise[0]), math.nan, 0
    if servo.has_estimate and samples >= 2:  # one sample at zero current: what pushes the carriage?
        plant.set_input(delayed(0.0))
        plant.step(dt)
        y0, begin = plant.read().position + float(noise[1]), 1
        moved = y0 - (first.position + float(noise[0]))
        if abs(moved) > p.threshold:
            d0 = p.model.first_sample(moved)
            caught = float(d0[0])
            y0 = _initialise(servo, p.model, y0, d0, samples, 1 - samples - samples)
        else:
            servo.start(y0, 1 - samples)
    else:
        servo.start(y0, -samples)
    out, travel = first, 0.0
    for k in range(begin, samples):
        if stop.requested:
            raise KeyboardInterrupt
        if k:
            out = plant.read()
        travel = max(travel, abs(out.position - first.position))
        plant.set_input(delayed(servo(out.position + float(noise[k]))))
        plant.step(dt)
    travel = max(travel, abs(plant.read().position - first.position))
    return Hold(samples * dt, y0, servo.estimate(), travel, caught)


def _initialise(servo: _Servo, m: Model, y: float, d0: np.ndarray, count: int, sample: int) -> float:
    """The controller servos its own model carrying `d0`, at rest at `y`, for `count` samples from
    `sample` on (ending before the hold's second sample): its estimate becomes d0 with the plant at
    rest. Returns the position it was reset at, which it holds."""
    x = m.at_rest(y - float((m.Cd @ d0)[0]))
    flight: deque[float] = deque([0.0] * m.delay)
    y_model = float((m.C @ x + m.Cd @ d0)[0])
    servo.start(y_model, sample)
    held = y_model
    for _ in range(count):
        flight.append(servo(y_model))
        u = flight.popleft()
        x = m.A @ x + m.B[:, 0] * u + m.Bd @ d0
        y_model = float((m.C @ x + m.Cd @ d0)[0])
    return held


class _Python:
    """The Python controller as a `_Servo`: it holds the position it was reset at."""

    def __init__(self, controller: ctl.Controller) -> None:
        self.controller = controller
        self.has_estimate = controller.aug.nd > 0
        self._reference = ctl.reference_at((), 0.0, controller.dt, [0.0])
        self._d_hat = math.nan

    def start(self, y: float, sample: int) -> None:
        self.controller.reset(y)
        self._reference = ctl.reference_at((), 0.0, self.controller.dt, y)

    def __call__(self, y: float) -> float:
        step = self.controller.step(y, self._reference)
        self._d_hat = float(step.d_hat[0]) if step.d_hat.size else math.nan
        return float(step.u[0])

    def estimate(self) -> float:
        return self._d_hat


class _Fmu:
    """The controller FMU as a `_Servo`: started at the time of `sample` with no move request (it holds
    the position it was started at), one sample per call."""

    def __init__(self, ctrl: ControllerFmu) -> None:
        self.ctrl, self.dt = ctrl, ctrl.info.dt
        self.has_estimate = ctrl.info.nd > 0
        self._sample = 0

    def start(self, y: float, sample: int) -> None:
        self._sample = sample
        self.ctrl.start(y, 0.0, 0.0, 0, start_time=sample * self.dt)
        self._step = self.ctrl.stepper(self.dt)

    def __call__(self, y: float) -> float:
        self._step(self._sample * self.dt, y, 0, 0.0, 0.0)
        self._sample += 1
        return float(self.ctrl.reals[0])

    def estimate(self) -> float:
        return float(self.ctrl.reals[1]) if self.has_estimate else math.nan


def hold_controller(
    p: HoldPlan, controller: ctl.Controller, plant: fmu_mod.Plant, delayed: ActuationDelay, stop: StopRequest
) -> Hold:
    """The hold with the Python controller; the plant then stands at t = 0, `delayed` holds the
    currents still on their way."""
    return _hold(_Python(controller), p, plant, delayed, stop)


def hold_controller_fmu(
    p: HoldPlan, ctrl: ControllerFmu, plant: fmu_mod.Plant, delayed: ActuationDelay, stop: StopRequest
) -> Hold:
    """The hold with the controller FMU (started before t = 0: at the hold's start, or earlier by the
    samples of the estimate's initialisation)."""
    return _hold(_Fmu(ctrl), p, plant, delayed, stop)
