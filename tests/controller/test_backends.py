"""The backends agree: same horizon every sample, inputs within 1e-6, terminal equalities to 1e-9 m."""

import numpy as np
import pytest

from benchmarks.controller_baselines import rebuild_every_sample
from controller import KINDS, Move, reference_at

SCENARIOS = {
    # the paper's move with noise and a Coulomb + cogging input disturbance
    "paper": dict(moves=(Move(0.4, 0.2, 0.6),), duration=2.5),
    # too short a motion time (time-optimal, bounds binding), then back within the bounds
    "time-optimal": dict(moves=(Move(0.05, 0.2, 0.1), Move(0.9, -0.2, 0.5)), duration=1.6),
}


_CACHE: dict = {}


def run_backend(paper_controller, sim, kind, backend, scenario, rebuild=False, **overrides):
    """The closed loop of one controller on one scenario, computed once per test session; ``rebuild``:
    with the benchmark's baseline solvers, set up again at every solve."""
    key = (kind, backend, scenario, rebuild, tuple(sorted(overrides.items())))
    if key not in _CACHE:
        ctrl = paper_controller(kind, backend=backend, **overrides)
        if rebuild:
            rebuild_every_sample(ctrl)
        _CACHE[key] = sim.run(ctrl, disturbance=sim.cogging, noise=0.5e-6, seed=3, **SCENARIOS[scenario])
    return _CACHE[key]


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("kind", KINDS)
def test_backends_choose_the_same_horizon_and_inputs(paper_controller, sim, kind, scenario):
    runs = {b: run_backend(paper_controller, sim, kind, b, scenario) for b in ("fast", "daqp", "osqp")}
    ref = runs["fast"]
    for backend in ("daqp", "osqp"):
        other = runs[backend]
        assert [s.n for s in other.steps] == [s.n for s in ref.steps], backend
        assert [s.status for s in other.steps] == [s.status for s in ref.steps], backend
        np.testing.assert_allclose(other.u, ref.u, rtol=0, atol=1e-6, err_msg=backend)
    if scenario == "time-optimal" and kind != "offset-free-mpc":
        assert any(s.status == "time-optimal" for s in ref.steps)
        assert any(s.iterations > 0 for s in ref.steps)  # the exact QP was needed


@pytest.mark.parametrize("backend", ["fast", "daqp", "osqp"])
def test_terminal_equalities_hold_to_a_nanometre(paper_controller, sim, backend):
    for scenario in SCENARIOS:
        run = run_backend(paper_controller, sim, "offset-free-eompc", backend, scenario)
        moves = SCENARIOS[scenario]["moves"]
        for t, step in zip(run.t, run.steps, strict=True):
            y_ref = reference_at(moves, t, 0.01, np.zeros(1)).y_ref[0]
            assert step.status in ("optimal", "time-optimal")
            np.testing.assert_allclose(step.y_plan[step.n :, 0], y_ref, rtol=0, atol=1e-9)
            np.testing.assert_allclose(step.u_plan[step.n :, 0], step.u_ref[0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind", ["offset-free-eompc", "offset-free-mpc"])
def test_osqp_warm_and_cold_starts_agree(paper_controller, sim, kind):
    for scenario in SCENARIOS:
        warm = run_backend(paper_controller, sim, kind, "osqp", scenario)
        cold = run_backend(paper_controller, sim, kind, "osqp", scenario, warm_start=False)
        assert [s.n for s in warm.steps] == [s.n for s in cold.steps]
        np.testing.assert_allclose(warm.u, cold.u, rtol=0, atol=1e-6)
        assert sum(s.iterations for s in warm.steps) < sum(s.iterations for s in cold.steps)


def test_rebuilt_baselines_agree_with_the_prepared_solvers(paper_controller, sim):
    ref = run_backend(paper_controller, sim, "offset-free-eompc", "fast", "time-optimal")
    for backend in ("daqp", "osqp"):
        naive = run_backend(paper_controller, sim, "offset-free-eompc", backend, "time-optimal", rebuild=True)
        assert [s.n for s in naive.steps] == [s.n for s in ref.steps]
        np.testing.assert_allclose(naive.u, ref.u, rtol=0, atol=1e-6)
