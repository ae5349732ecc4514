"""OSQP backend: every OSQP problem is factorised once, at construction, and never again.

OSQP refactorises its KKT matrix on a rho update (adaptive rho) and, with its per-row rho, on an
update of the bounds that changes a row's class (loose / equality / inequality); the planners keep
one problem per horizon whose rows never change class, with adaptive rho off. The OSQP solver class
is replaced by a counting subclass for these tests, so the controller itself carries no counters.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import osqp
import pytest
from test_backends import SCENARIOS, run_backend

from controller import KINDS
from controller.qp import OSQP_INFTY, OSQPProblem


def row_pattern(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What OSQP's row classes depend on: rows with l == u, infinite bounds, and the finite gaps u - l."""
    infinite_lower, infinite_upper = lower <= -OSQP_INFTY, upper >= OSQP_INFTY
    gap = np.where(infinite_lower | infinite_upper, 0.0, upper - lower)
    return lower == upper, np.stack([infinite_lower, infinite_upper]), gap


def same_pattern(a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...]) -> bool:
    return (
        np.array_equal(a[0], b[0])
        and np.array_equal(a[1], b[1])
        and bool(np.all(np.abs(b[2] - a[2]) <= 1e-9 * (1.0 + np.abs(a[2]))))
    )


class CountingOSQP(osqp.OSQP):
    """osqp.OSQP counting set-ups, solves, rho updates and the bound updates that change a row class."""

    instances: list[CountingOSQP] = []

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.setups = self.solves = self.rho_updates = self.type_changes = 0
        self.settings_used: dict[str, Any] = {}
        CountingOSQP.instances.append(self)

    def setup(self, P: Any, q: Any, A: Any, lower: Any, upper: Any, **settings: Any) -> Any:
        self.setups += 1
        self.settings_used = settings
        self.pattern = row_pattern(np.asarray(lower), np.asarray(upper))
        return super().setup(P, q, A, lower, upper, **settings)

    def update(self, **kwargs: Any) -> Any:
        if not same_pattern(self.pattern, row_pattern(kwargs["l"], kwargs["u"])):
            self.type_changes += 1
        return super().update(**kwargs)

    def solve(self, *args: Any, **kwargs: Any) -> Any:
        res = super().solve(*args, **kwargs)
        self.solves += 1
        self.rho_updates += int(res.info.rho_updates)
        return res

    @property
    def factorisations(self) -> int:
        return self.setups + self.rho_updates + self.type_changes


@pytest.fixture
def counting_osqp(monkeypatch):
    monkeypatch.setattr(osqp, "OSQP", CountingOSQP)
    CountingOSQP.instances = []
    return CountingOSQP.instances


@pytest.mark.parametrize("kind", KINDS)
def test_no_factorisation_after_setup_over_the_scenarios(paper_controller, sim, kind, counting_osqp):
    for scenario in SCENARIOS:
        counting_osqp.clear()
        ctrl = paper_controller(kind, backend="osqp")
        built = list(counting_osqp)
        expected = 1 if kind == "offset-free-mpc" else ctrl.n_max - ctrl.settings.n_min + 1  # one per horizon
        assert len(built) == expected
        assert all(qp.setups == 1 and qp.solves == 0 for qp in built)
        run = sim.run(ctrl, disturbance=sim.cogging, noise=0.5e-6, seed=3, **SCENARIOS[scenario])
        ref = run_backend(paper_controller, sim, kind, "fast", scenario)
        assert [s.n for s in run.steps] == [s.n for s in ref.steps]
        assert counting_osqp == built  # no solver set up during the run
        assert sum(qp.solves for qp in built) >= len(run.steps)
        for i, qp in enumerate(built):
            assert qp.settings_used["adaptive_rho"] is False
            assert (qp.setups, qp.rho_updates, qp.type_changes, qp.factorisations) == (1, 0, 0, 1), (scenario, i)
        if kind != "offset-free-mpc":  # the horizon changes every sample of a move: several objects used
            assert sum(qp.solves > 0 for qp in built) > 10


def test_a_row_type_change_is_detected(counting_osqp):
    """The check behind type_changes: it sees what would make OSQP refactorise."""
    qp = OSQPProblem(np.eye(2), np.eye(2), np.array([1.0, -1.0]), np.array([1.0, 1.0]), warm_start=True)
    (solver,) = counting_osqp
    qp.lower[:] = [2.0, -1.5]  # same pattern: equality stays equality, the inequality is shifted
    qp.upper[:] = [2.0, 0.5]
    qp.solve()
    assert solver.type_changes == 0 and solver.factorisations == 1
    qp.lower[0] = 1.0  # the equality row becomes an inequality
    qp.solve()
    qp.lower[:] = [2.0, -np.inf]  # an infinite bound appears
    qp.upper[:] = [2.0, np.inf]
    qp.solve()
    assert solver.type_changes == 2
