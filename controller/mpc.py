"""Offset-free MPC, Eq. (6): the paper's tracking baseline.

minimise sum_{k=0}^{Nmax-1} |u_k - u_ref|^2_Ru + |y_k - y_ref|^2_Qy over u_0..u_(Nmax-1), subject to
the augmented dynamics from (x^, d^), bounds on E u_k and on y_k (or F x_k) for k = 1..N_max, with
(x_ref, u_ref) from Eq. (5). No terminal constraint: positioning comes from Q_y.

Backends as for EOMPC: ``fast`` = the unconstrained optimum (one prepared matrix on the sample
vector) when it satisfies every bound, else the exact condensed QP by DAQP (set up once, only f and
the bounds change); ``daqp`` = always DAQP; ``osqp`` = OSQP on the same condensed QP (set up once), refined exactly on its
active set with a KKT certificate, else decided by DAQP. When the bounds cannot be met (e.g. the
estimate is already outside an output bound) the fallback is the unconstrained plan with its inputs
clipped to the bounds.
"""

from __future__ import annotations

import numpy as np

from .model import AugmentedModel
from .prediction import Bounds, Layout, horizon_maps
from .qp import DenseQP, OSQPProblem, kkt_refine
from .target import TargetCalculator

__all__ = ["OffsetFreeMPCPlanner", "STATUS_MPC_OPTIMAL", "STATUS_MPC_FALLBACK"]

STATUS_MPC_OPTIMAL = "optimal"
STATUS_MPC_FALLBACK = "fallback: bounds cannot be met, clipped unconstrained plan"


class OffsetFreeMPCPlanner:
    """Eq. (6) prepared once for horizon N_max."""

    def __init__(
        self,
        aug: AugmentedModel,
        target: TargetCalculator,
        layout: Layout,
        bounds: Bounds,
        Ru: np.ndarray,
        Qy: np.ndarray,
        n_max: int,
        backend: str,
        warm_start: bool = True,
        rebuild: bool = False,
    ) -> None:
        plant = aug.plant
        n, m, p, nv = plant.n, plant.m, plant.p, layout.nv
        self.aug, self.layout, self.bounds, self.n_max, self.backend = aug, layout, bounds, n_max, backend
        self.n, self.m = n, m
        maps = horizon_maps(aug, target, layout, bounds, n_max, n_max, terminal=False)
        self.maps = maps
        nU = n_max * m
        self.n_plan = n_max * m + (n_max + 1) * p
        planV, planU = maps.plan[:, :nv], maps.plan[:, nv:]
        conV, conU = maps.con[:, :nv], maps.con[:, nv:]
        self.planV, self.planU, self.conV, self.conU = planV, planU, conV, conU
        # tracking errors over xi = [v; U]
        Eu_v = planV[:nU] - np.tile(maps.u_ref, (n_max, 1))
        Eu_U = planU[:nU]
        ysl = slice(nU, nU + n_max * p)  # y_0..y_(Nmax-1)
        Ey_v = planV[ysl] - np.tile(layout.rsel, (n_max, 1))
        Ey_U = planU[ysl]
        Wu = np.kron(np.eye(n_max), Ru)
        Wy = np.kron(np.eye(n_max), Qy)
        H = 2.0 * (Eu_U.T @ Wu @ Eu_U + Ey_U.T @ Wy @ Ey_U)
        H = 0.5 * (H + H.T)
        self.H = H
        self.Fmap = 2.0 * (Eu_U.T @ Wu @ Eu_v + Ey_U.T @ Wy @ Ey_v)  # f = Fmap v
        self.Hinv = np.linalg.inv(H)
        K = -self.Hinv @ self.Fmap  # unconstrained optimum U = K v
        self.K = K
        plan_uc = planV + planU @ K
        con_uc = conV + conU @ K
        self.ln = np.ascontiguousarray(np.vstack([plan_uc, con_uc, -con_uc]))
        self.ln_bounds = np.concatenate([maps.hi, -maps.lo])
        rows = np.arange(conU.shape[0])
        if bounds.e_is_identity:
            gen, n_simple = rows[n_max * bounds.qu :], nU
        else:
            gen, n_simple = rows, 0
        self.gen, self.n_simple = gen, n_simple
        self.qp_bmap = np.ascontiguousarray(np.vstack([np.zeros((n_simple, nv)), -conV[gen]]))
        self.qp_b0u = np.concatenate([np.tile(bounds.hi_u, n_max) if n_simple else np.zeros(0), maps.hi[gen]])
        self.qp_b0l = np.concatenate([np.tile(bounds.lo_u, n_max) if n_simple else np.zeros(0), maps.lo[gen]])
        self.qp = DenseQP(H, conU[gen], np.zeros(n_simple + gen.size, dtype=np.int32), rebuild=rebuild)
        self._osqp = None
        if backend == "osqp":
            self._osqp = OSQPProblem(H, conU, maps.lo, maps.hi, warm_start=warm_start, rebuild=rebuild)
            if not rebuild:
                self._osqp.setup()  # factorised once here; the row types never change (no terminal rows)

    def osqp_problems(self) -> dict:
        """The OSQP problem by horizon (only N_max; backend ``osqp``), for diagnostics and tests."""
        return {self.n_max: self._osqp} if self._osqp is not None else {}

    def reset(self) -> None:
        """Nothing carries over between samples of this planner but solver warm starts."""

    def plan(self, v: np.ndarray, k_star: int) -> tuple[np.ndarray, int, str, int, int]:
        """(plan vector [u_plan; y_plan], N_max, status, QPs solved, solver iterations)."""
        if self.backend == "fast":
            c = self.ln @ v
            if (c[self.n_plan :] <= self.ln_bounds).all():
                return c, self.n_max, STATUS_MPC_OPTIMAL, 1, 0
        qps, iters = 0, 0
        if self.backend == "osqp":
            U, it = self._solve_osqp(v)
            qps, iters = qps + 1, iters + it
            if U is not None:
                return self.planV @ v + self.planU @ U, self.n_max, STATUS_MPC_OPTIMAL, qps, iters
        f = self.Fmap @ v
        bmap_v = self.qp_bmap @ v
        res = self.qp.solve(f, self.qp_b0u + bmap_v, self.qp_b0l + bmap_v)
        qps, iters = qps + 1, iters + res.iterations
        if res.x is not None:
            return self.planV @ v + self.planU @ res.x, self.n_max, STATUS_MPC_OPTIMAL, qps, iters
        U = self.K @ v
        if self.bounds.e_is_identity:
            U = np.clip(U, np.tile(self.bounds.lo_u, self.n_max), np.tile(self.bounds.hi_u, self.n_max))
        return self.planV @ v + self.planU @ U, self.n_max, STATUS_MPC_FALLBACK, qps, iters

    def _solve_osqp(self, v: np.ndarray):
        qp = self._osqp
        shift = self.conV @ v
        np.subtract(qp.l0, shift, out=qp.l)
        np.subtract(qp.u0, shift, out=qp.u)
        f = self.Fmap @ v
        qp.q[:] = f
        z, y, status, iters = qp.solve()
        if status not in (1, 2):
            return None, iters
        rows = np.arange(self.conU.shape[0])
        a_hi, a_lo = qp.active_sets(z, y, rows)
        U = kkt_refine(self.Hinv, f, np.zeros((0, self.n_max * self.m)), np.zeros(0), self.conU, qp.l, qp.u, a_hi, a_lo)
        return U, iters
