"""The naive implementations the controller's prepared ones are measured against (bench_controller.py)
and checked against (tests/controller): QP solvers set up from scratch at every solve, and the
prediction maps built by stepping the model one sample at a time.

Nothing in the controller package uses this module.
"""

from __future__ import annotations

import daqp
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from controller._introspection import qp_solvers
from controller.base import Controller
from controller.model import AugmentedModel
from controller.prediction import Bounds, Layout
from controller.qp import DAQP_ITER_LIMIT, DAQP_PRIMAL_TOL, DenseQP, OSQPProblem, OSQPSolution, QPResult
from controller.target import TargetCalculator

__all__ = ["RebuiltDenseQP", "RebuiltOSQPProblem", "rebuild_every_sample", "stepwise_maps"]


class RebuiltDenseQP(DenseQP):
    """DAQP set up and factorised at every solve (``daqp.solve``), the dense baseline."""

    def solve(self, f: NDArray[np.float64], upper: NDArray[np.float64], lower: NDArray[np.float64]) -> QPResult:
        x, _, flag, info = daqp.solve(
            self.H, f, self.A, upper, lower, self.sense, primal_tol=DAQP_PRIMAL_TOL, iter_limit=DAQP_ITER_LIMIT
        )
        return self._result(x, flag, info)


class RebuiltOSQPProblem(OSQPProblem):
    """OSQP handed the condensed QP and set up from scratch (matrices included) at every solve."""

    def __init__(self, problem: OSQPProblem) -> None:
        super().__init__(
            problem.P.toarray(),
            problem.A_dense,
            problem.lower0,
            problem.upper0,
            warm_start=problem.settings["warm_starting"],
            rho=problem.settings["rho"],
        )
        self._P_dense = problem.P.toarray()  # upper triangle, all OSQP reads

    def solve(self) -> OSQPSolution:
        self.P = sp.triu(sp.csc_matrix(self._P_dense), format="csc")
        self.A = sp.csc_matrix(self.A_dense)
        self._solver = self.setup()
        return self._solve()


def rebuild_every_sample(controller: Controller) -> Controller:
    """Swap the controller's QP solvers for the baselines above (the closed-form shortcut of the
    ``fast`` backend and the fallback QP stay as they are); returns the controller."""
    solvers = qp_solvers(controller)
    solvers.exact = {N: RebuiltDenseQP(qp.H, qp.A, qp.sense) for N, qp in solvers.exact.items()}
    solvers.osqp = {N: RebuiltOSQPProblem(qp) for N, qp in solvers.osqp.items()}
    return controller


def stepwise_maps(
    aug: AugmentedModel, target: TargetCalculator, layout: Layout, bounds: Bounds, N: int, n_max: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """What :class:`controller.prediction.Predictor` computes, the plain way (F = None): (x_all, plan,
    bounded) of horizon N by stepping x+ = A x + B u_k + Bd d on linear maps of [v; U]."""
    plant = aug.plant
    n, m, nv = plant.n, plant.m, layout.nv
    ncol = nv + N * m
    x_of = np.hstack([layout.xsel, np.zeros((n, N * m))])
    d_of = np.hstack([layout.dsel, np.zeros((layout.nd, N * m))])
    u_ref = target.Tu_d @ layout.dsel + target.Tu_y @ layout.rsel
    u_maps = []
    for k in range(n_max):
        u_k = np.zeros((m, ncol))
        if k < N:
            u_k[:, nv + k * m : nv + (k + 1) * m] = np.eye(m)
        else:
            u_k[:, :nv] = u_ref
        u_maps.append(u_k)
    x, xs = x_of, [x_of]
    for k in range(n_max):
        x = plant.A @ x + plant.B @ u_maps[k] + aug.Bd @ d_of
        xs.append(x)
    ys = [plant.C @ x + aug.Cd @ d_of for x in xs]
    plan = np.vstack(u_maps + ys)
    bounded = np.vstack([bounds.E @ u for u in u_maps] + ys[1:])
    return np.stack(xs), plan, bounded
