"""Closed-loop helpers for the controller tests: the exact discrete model simulated in numpy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from controller import (
    PAPER_ESTIMATOR_GAIN,
    PAPER_MODEL,
    ControllerSettings,
    EstimatorSettings,
    Move,
    make_controller,
    reference_at,
)

PAPER_MOVE = (Move(request_time=0.4, target=0.2, motion_time=0.6),)


@dataclass
class Run:
    t: np.ndarray
    y: np.ndarray  # true plant output before each step
    u: np.ndarray  # applied input
    steps: list

    def y_at(self, t: float) -> float:
        return float(self.y[int(round(t / 0.01))])

    @property
    def energy(self) -> float:
        return float(np.sum(self.u**2))


def paper_settings(kind: str, **overrides) -> ControllerSettings:
    est = EstimatorSettings(gain=PAPER_ESTIMATOR_GAIN) if kind != "eompc" else EstimatorSettings()
    return ControllerSettings(estimator=est, **overrides)


COGGING_PHASE = np.arcsin(0.69) - 2.0 * np.pi * 0.2 / 0.03  # d(0.2 m, +) = 0.369 A (docs/conventions.md §4)


def cogging(y: float) -> float:
    """Paper-style input disturbance for a positive move: Coulomb 0.30 A plus 0.1 A cogging, 30 mm period."""
    return 0.30 + 0.1 * np.sin(2.0 * np.pi * y / 0.03 + COGGING_PHASE)


def simulate(
    ctrl,
    moves=PAPER_MOVE,
    duration: float = 2.5,
    disturbance=None,
    noise: float = 0.0,
    seed: int = 0,
    model=PAPER_MODEL,
) -> Run:
    """Closed loop on the exact discrete model: estimate and control, then step the plant."""
    rng = np.random.default_rng(seed)
    A, B, C = model.A, model.B, model.C
    x = np.zeros(model.n)
    ctrl.reset(np.zeros(model.p))
    n_steps = int(round(duration / model.dt))
    ts, ys, us, steps = [], [], [], []
    for k in range(n_steps):
        t = k * model.dt
        y = C @ x
        step = ctrl.step(y + noise * rng.standard_normal(model.p), reference_at(moves, t, model.dt, np.zeros(model.p)))
        d = 0.0 if disturbance is None else disturbance(float(y[0]))
        x = A @ x + B @ (step.u + d)
        ts.append(t)
        ys.append(float(y[0]))
        us.append(float(step.u[0]))
        steps.append(step)
    return Run(np.array(ts), np.array(ys), np.array(us), steps)


@pytest.fixture(scope="session")
def paper_controller():
    def build(kind: str = "offset-free-eompc", **overrides):
        return make_controller(kind, PAPER_MODEL, paper_settings(kind, **overrides))

    return build


@pytest.fixture(scope="session")
def sim():
    """The closed-loop helpers as one fixture: sim.run(...), sim.settings(kind, ...), sim.cogging, sim.PAPER_MOVE."""

    class Helpers:
        run = staticmethod(simulate)
        settings = staticmethod(paper_settings)
        cogging = staticmethod(cogging)
        PAPER_MOVE = PAPER_MOVE

    return Helpers
