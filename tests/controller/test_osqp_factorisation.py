"""OSQP backend: every OSQP problem is factorised once, at construction, and never again.

OSQP refactorises its KKT matrix on a rho update (adaptive rho) and, with its per-row rho, on an
update of l / u that changes a row's class (loose / equality / inequality); the planners keep one
problem per horizon whose rows never change class, with adaptive rho off.
"""

import numpy as np
import pytest
from test_backends import SCENARIOS, run_backend

from controller import KINDS
from controller.qp import OSQPProblem


@pytest.mark.parametrize("kind", KINDS)
def test_no_factorisation_after_setup_over_the_scenarios(paper_controller, sim, kind):
    for scenario in SCENARIOS:
        ctrl = paper_controller(kind, backend="osqp")
        problems = ctrl.planner.osqp_problems()
        assert problems and all(qp.setups == 1 and qp.solves == 0 for qp in problems.values())
        run = sim.run(ctrl, disturbance=sim.cogging, noise=0.5e-6, seed=3, **SCENARIOS[scenario])
        ref = run_backend(paper_controller, sim, kind, "fast", scenario)
        assert [s.n for s in run.steps] == [s.n for s in ref.steps]
        solves = sum(qp.solves for qp in problems.values())
        assert solves >= len(run.steps)
        for N, qp in problems.items():
            assert qp.settings["adaptive_rho"] is False
            assert (qp.setups, qp.rho_updates, qp.type_changes, qp.factorisations) == (1, 0, 0, 1), (scenario, N)
        if kind != "offset-free-mpc":  # the horizon changes every sample of a move: several objects used
            assert sum(qp.solves > 0 for qp in problems.values()) > 10


def test_a_row_type_change_is_detected():
    """The check behind type_changes: it sees what would make OSQP refactorise."""
    P = np.eye(2)
    A = np.eye(2)
    qp = OSQPProblem(P, A, np.array([1.0, -1.0]), np.array([1.0, 1.0]), warm_start=True, rebuild=False)
    qp.setup()
    qp.l[:] = [2.0, -1.5]  # same pattern: equality stays equality, the inequality is shifted
    qp.u[:] = [2.0, 0.5]
    qp.solve()
    assert qp.type_changes == 0 and qp.factorisations == 1
    qp.l[0] = 1.0  # the equality row becomes an inequality
    qp.solve()
    qp.l[:] = [2.0, -np.inf]  # an infinite bound appears
    qp.u[:] = [2.0, np.inf]
    qp.solve()
    assert qp.type_changes == 2
