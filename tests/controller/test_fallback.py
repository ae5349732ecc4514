"""The fallback when the position bound cannot be met: the plan brakes as hard as the current bound allows.

Near a position bound and moving towards it too fast to stop inside, no horizon is feasible. Full
braking (u = u_min, or u_max towards the lower bound) from that state, predicted with the same
augmented model, gives the smallest overshoot that any input sequence inside the bounds can give
for this model (an integrator with a stable pole: braking harder earlier only lowers the peak). The
fallback plan's predicted overshoot must stay within 5 % of it over a grid of states near both
bounds, and a state that can still stop inside must get a plan that does.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from controller import PAPER_MODEL, ControllerSettings, make_controller
from controller.fallback import STATUS_FALLBACK_OVERSHOOT

Y_MAX, U_MAX, N_MAX = 0.25, 3.0, 80
GAPS_M = (0.0, 2e-4, 1e-3, 5e-3)  # distance from the bound
SPEEDS = (0.05, 0.2, 0.5, 1.0)  # m/s towards the bound
DISTURBANCES_A = (-0.3, 0.0, 0.3)
TARGETS = (0.25, 0.2)  # as a fraction of the move direction: at the bound, and inside


def state_of(p: float, v: float) -> np.ndarray:
    """The model state whose output is p now and p + v dt one sample later (u = 0, d = 0)."""
    A, C, dt = PAPER_MODEL.A, PAPER_MODEL.C, PAPER_MODEL.dt
    return np.linalg.solve(np.vstack([C, C @ A]), [p, p + v * dt])


def sample_of(ctrl, p: float, v: float, d: float, y_ref: float) -> np.ndarray:
    layout = ctrl.layout
    sample = np.zeros(layout.nv)
    x = state_of(p, v)
    sample[layout.sl_x] = np.r_[x, d][: layout.na]
    sample[layout.sl_y] = p
    sample[layout.sl_r] = y_ref
    return sample


def braking_peak(ctrl, p: float, v: float, d: float, u: float) -> float:
    """The extreme output of the augmented model under constant u from the state (p, v, d)."""
    model = ctrl.planner.setup.model
    x = np.r_[state_of(p, v), d][: model.A.shape[0]]
    outputs = []
    for _ in range(3 * N_MAX):
        outputs.append(float((model.C @ x)[0]))
        x = model.A @ x + model.B[:, 0] * u
    return max(outputs) if u < 0 else min(outputs)


@pytest.mark.parametrize("kind", ["offset-free-eompc", "eompc"])
@pytest.mark.parametrize("backend", ["fast", "daqp"])
def test_the_fallback_overshoots_at_most_5_percent_more_than_full_braking(kind, backend):
    ctrl = make_controller(kind, PAPER_MODEL, ControllerSettings(backend=backend))
    unavoidable = 0
    for side, gap, speed, d, target in itertools.product((1, -1), GAPS_M, SPEEDS, DISTURBANCES_A, TARGETS):
        if kind == "eompc" and d != 0.0:
            continue  # EOMPC has no disturbance state
        p, v, y_ref = side * (Y_MAX - gap), side * speed, side * target
        plan = ctrl.planner.plan(sample_of(ctrl, p, v, d, y_ref), 0)
        outputs = plan.vector[N_MAX:]
        assert np.all(np.abs(plan.vector[:N_MAX]) <= U_MAX + 1e-9)  # the current bound holds
        overshoot = side * (outputs.max() if side > 0 else outputs.min()) - Y_MAX
        least = side * braking_peak(ctrl, p, v, d, -side * U_MAX) - Y_MAX
        where = (p, v, d, y_ref, plan.status)
        if least > 0.0:
            unavoidable += 1
            assert plan.status == STATUS_FALLBACK_OVERSHOOT, where
            assert overshoot <= 1.05 * least + 1e-9, where
        else:
            assert overshoot <= 1e-9, where  # it can stop inside: it does
    assert unavoidable >= 40  # the grid does reach states that cannot stop inside


def test_the_example_state_brakes_instead_of_accelerating():
    """At 0.2495 m, 0.15 m/s towards the 0.25 m bound with d = -0.3 A, the clipped least-norm plan
    pushed on (+0.246 A, peak 0.2566 m); full braking peaks at 0.2503 m."""
    ctrl = make_controller("offset-free-eompc", PAPER_MODEL, ControllerSettings())
    plan = ctrl.planner.plan(sample_of(ctrl, 0.2495, 0.15, -0.3, 0.25), 0)
    assert plan.vector[0] == pytest.approx(-U_MAX, abs=1e-6)
    assert plan.vector[N_MAX:].max() == pytest.approx(braking_peak(ctrl, 0.2495, 0.15, -0.3, -U_MAX), abs=1e-7)
