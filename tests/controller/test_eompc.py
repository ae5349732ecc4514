"""Offset-free EOMPC and EOMPC: the closed form, the closed loop, bounds, time-optimality, fallback."""

import numpy as np
import pytest

from controller import KINDS, PAPER_MODEL, ControllerError, ControllerSettings, Move, Reference, make_controller

DT = 0.01
Y_REF = 0.2


def closed_form_min_energy(N: int, y_ref: float) -> np.ndarray:
    """Least-norm inputs from rest at 0 to rest at y_ref in N samples: x_N = x_ref, u = 0 after."""
    A, B, C = PAPER_MODEL.A, PAPER_MODEL.B, PAPER_MODEL.C
    Gamma = np.hstack([np.linalg.matrix_power(A, N - 1 - j) @ B for j in range(N)])
    x_ref = np.full(2, y_ref / C.sum())  # at rest both states are equal (integrator, docs/conventions.md §2)
    return Gamma.T @ np.linalg.solve(Gamma @ Gamma.T, x_ref)


def test_closed_form_is_the_documented_figure():
    u = closed_form_min_energy(60, Y_REF)
    assert np.sum(u**2) == pytest.approx(158.904, rel=1e-5)  # docs/conventions.md §5 (3 decimals)
    assert np.max(np.abs(u)) == pytest.approx(1.80, abs=0.005)


@pytest.mark.parametrize("backend", ["fast", "daqp", "osqp"])
def test_minimum_energy_plan_equals_the_closed_form(paper_controller, backend):
    ctrl = paper_controller("offset-free-eompc", backend=backend)
    ctrl.reset([0.0])
    step = ctrl.step([0.0], Reference(np.array([Y_REF]), 60))
    u_cf = closed_form_min_energy(60, Y_REF)
    assert step.n == 60 and step.status == "optimal"
    assert np.sum(step.u_plan**2) == pytest.approx(np.sum(u_cf**2), rel=1e-6)
    np.testing.assert_allclose(step.u_plan[:60, 0], u_cf, atol=1e-6)
    np.testing.assert_allclose(step.u_plan[60:], 0.0, atol=1e-9)
    # terminal equalities y_k = y_ref for k >= N, to 1e-9 m
    np.testing.assert_allclose(step.y_plan[60:, 0], Y_REF, atol=1e-9)


def test_nominal_closed_loop_with_n_min_2_reproduces_the_closed_form(paper_controller, sim):
    run = sim.run(paper_controller("offset-free-eompc", n_min=2), duration=1.5)
    assert run.energy == pytest.approx(np.sum(closed_form_min_energy(60, Y_REF) ** 2), rel=1e-6)
    assert run.y_at(1.0) == pytest.approx(Y_REF, abs=1e-9)
    assert np.max(np.abs(run.y[100:] - Y_REF)) < 1e-9


def test_nominal_closed_loop_with_n_min_6_is_the_documented_figure(paper_controller, sim):
    run = sim.run(paper_controller("offset-free-eompc", n_min=6), duration=1.5)
    assert run.energy == pytest.approx(156.54, abs=0.01)  # docs/conventions.md §5
    assert Y_REF - run.y_at(1.0) == pytest.approx(0.43e-3, abs=0.01e-3)
    # docs/conventions.md §5: "settles exactly only at about t = 1.27 s"; the receding N_min plan converges
    # geometrically, below 0.1 um from 1.25 s and 1e-10 m by 1.5 s
    assert np.max(np.abs(run.y[125:] - Y_REF)) < 1e-7
    assert abs(run.y_at(1.49) - Y_REF) < 1e-10


def test_constant_input_disturbance_gives_zero_offset_only_with_the_disturbance_model(paper_controller, sim):
    offset_free = sim.run(paper_controller("offset-free-eompc"), disturbance=lambda y: 0.3)
    eompc = sim.run(paper_controller("eompc"), disturbance=lambda y: 0.3)
    assert np.max(np.abs(offset_free.y[-50:] - Y_REF)) < 1e-9
    assert np.min(np.abs(eompc.y[-50:] - Y_REF)) > 1e-4  # a steady offset (about 1.4 mm here)


def check_bounds(run, settings_u=3.0, settings_y=0.25, tol=1e-9):
    for step in run.steps:
        assert np.all(np.abs(step.u) <= settings_u + tol)
        assert np.all(np.abs(step.u_plan) <= settings_u + tol)
        assert np.all(np.abs(step.y_plan[1:]) <= settings_y + tol)


@pytest.mark.parametrize("kind", KINDS)
def test_bounds_hold_for_every_applied_input_and_predicted_output(paper_controller, sim, kind):
    run = sim.run(paper_controller(kind), disturbance=sim.cogging, noise=0.5e-6)
    check_bounds(run)
    tight = sim.run(
        paper_controller(kind, y_max=0.2005, u_max=2.0),
        moves=(Move(0.1, 0.2, 0.15),),
        duration=1.0,
        disturbance=sim.cogging,
    )
    check_bounds(tight, settings_u=3.0, settings_y=0.25)
    for step in tight.steps:
        assert step.u[0] <= 2.0 + 1e-9 and np.all(step.u_plan <= 2.0 + 1e-9)
        assert np.all(step.y_plan[1:] <= 0.2005 + 1e-9)


def at_rest_at_zero(ctrl, y_ref):
    """The sample vector at rest at 0 (x^ = 0, d^ = 0, u_prev = 0, y = 0) asked to go to y_ref."""
    sample = np.zeros(ctrl.layout.nv)
    sample[ctrl.layout.sl_r] = y_ref
    return sample


def test_feasibility_is_monotone_in_n(paper_controller):
    ctrl = paper_controller("offset-free-eompc", backend="daqp")
    for y_ref in (0.05, 0.2, -0.24):
        feasible = [ctrl.planner.feasible(at_rest_at_zero(ctrl, y_ref), N) for N in range(6, 81)]
        assert any(feasible) and not all(feasible)
        first = feasible.index(True)
        assert all(feasible[first:]), f"not monotone for y_ref = {y_ref}"


@pytest.mark.parametrize("backend", ["fast", "daqp", "osqp"])
def test_too_short_a_motion_time_gives_the_time_optimal_move(paper_controller, sim, backend):
    ctrl = paper_controller("offset-free-eompc", backend=backend, n_min=2)
    run = sim.run(ctrl, moves=(Move(0.0, 0.2, 0.1),), duration=0.6)
    first = run.steps[0]
    assert first.status == "time-optimal" and first.k_star == 10
    n_achieved = first.n  # achieved motion time n * dt
    assert 10 < n_achieved < 80
    assert np.max(np.abs(run.u)) == pytest.approx(3.0, abs=1e-9)
    assert np.max(np.abs(run.u)) <= 3.0 + 1e-9
    # it arrives exactly when it said (nominal plant) and the horizon counts down by one per sample
    assert run.y_at(n_achieved * DT) == pytest.approx(0.2, abs=1e-9)
    ns = [s.n for s in run.steps[: n_achieved - 1]]
    assert ns == list(range(n_achieved, 1, -1))
    # the reference time-optimal horizon: nothing shorter is feasible
    assert ctrl.planner.feasible(at_rest_at_zero(ctrl, 0.2), n_achieved)
    assert not ctrl.planner.feasible(at_rest_at_zero(ctrl, 0.2), n_achieved - 1)


def test_set_point_outside_the_bounds_goes_to_the_bound_and_says_so(paper_controller, sim):
    run = sim.run(paper_controller("offset-free-eompc", n_min=2), moves=(Move(0.1, 0.3, 0.6),), duration=1.5)
    statuses = {s.status for s in run.steps[10:]}
    assert statuses == {"fallback: set point outside the output bounds, clipped to them"}
    check_bounds(run)
    assert run.y_at(0.7) == pytest.approx(0.25, abs=1e-9)  # on time, at the bound


def test_no_feasible_horizon_gives_the_least_violation_fallback(paper_controller, sim):
    # 0.2 m with at most 0.2 A cannot be done within N_max = 80 samples
    ctrl = paper_controller("offset-free-eompc", u_min=-0.2, u_max=0.2)
    run = sim.run(ctrl, moves=(Move(0.0, 0.2, 0.6),), duration=0.5)
    assert run.steps[0].status == "fallback: no feasible N <= N_max, least-violation plan"
    check_bounds(run, settings_u=0.2)
    assert np.all(np.diff(run.y[1:]) > 0)  # it keeps moving towards the set point


def test_unknown_kind_names_it_and_lists_the_kinds():
    with pytest.raises(
        ControllerError, match=r"kind: expected one of offset-free-eompc, eompc, offset-free-mpc but found 'lqr'"
    ):
        make_controller("lqr", PAPER_MODEL, ControllerSettings())


def test_control_step_diagnostics_have_the_contract_shapes(paper_controller):
    ctrl = paper_controller("offset-free-eompc")
    assert ctrl.dt == 0.01 and ctrl.n_max == 80 and ctrl.kind == "offset-free-eompc"
    step = ctrl.step(np.array([0.0]), Reference(np.array([0.2]), 60))
    assert step.u.shape == (1,) and step.x_hat.shape == (2,) and step.d_hat.shape == (1,)
    assert step.u_ref.shape == (1,) and step.u_plan.shape == (80, 1) and step.y_plan.shape == (81, 1)
    assert isinstance(step.n, int) and step.k_star == 60 and step.qps >= 1 and step.solve_time_s > 0
    eompc = paper_controller("eompc").step(0.0, Reference(np.array([0.2]), 60))
    assert eompc.d_hat.shape == (0,)


def test_n_min_below_n_over_m_is_rejected():
    with pytest.raises(ControllerError, match=r"n_min: expected at least n/m = 2 samples .* but found 1"):
        make_controller("offset-free-eompc", PAPER_MODEL, ControllerSettings(n_min=1))


@pytest.mark.parametrize("backend", ["fast", "osqp"])
def test_general_selections_E_and_F(paper_controller, sim, backend):
    """E = [1; -1] with bounds (-3, -2) .. (3, 2) means |u| <= 2; F = C puts the bounds on C x = y."""
    ctrl = paper_controller(
        "offset-free-eompc",
        backend=backend,
        n_min=2,
        E=[[1.0], [-1.0]],
        u_min=[-3.0, -2.0],
        u_max=[3.0, 2.0],
        F=PAPER_MODEL.C,
    )
    run = sim.run(ctrl, moves=(Move(0.0, 0.2, 0.1),), duration=0.6)
    assert run.steps[0].status == "time-optimal"
    assert np.max(np.abs(run.u)) == pytest.approx(2.0, abs=1e-9)
    reference = sim.run(
        paper_controller("offset-free-eompc", n_min=2, u_min=-2.0, u_max=2.0),
        moves=(Move(0.0, 0.2, 0.1),),
        duration=0.6,
    )
    assert [s.n for s in run.steps] == [s.n for s in reference.steps]
    np.testing.assert_allclose(run.u, reference.u, atol=1e-6)
