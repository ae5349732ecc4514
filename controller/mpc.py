"""Offset-free MPC, Eq. (6): the paper's tracking baseline.

minimise sum_{k=0}^{Nmax-1} |u_k - u_ref|^2_Ru + |y_k - y_ref|^2_Qy over u_0..u_(Nmax-1), subject to
the augmented dynamics from (x^, d^), bounds on E u_k and on y_k (or F x_k) for k = 1..N_max, with
(x_ref, u_ref) from Eq. (5). No terminal constraint: positioning comes from Q_y.

Backends as for EOMPC: ``fast`` = the unconstrained optimum (one prepared matrix on the sample
vector) when it satisfies every bound, else the exact condensed QP by DAQP (set up once, only f and
the bounds change); ``daqp`` = always DAQP; ``osqp`` = OSQP on the same condensed QP (set up once),
refined exactly on its active set with a KKT certificate, else decided by DAQP. When the bounds
cannot be met (e.g. the estimate is already outside an output bound) the fallback is the
unconstrained plan with its inputs clipped to the bounds.

Glossary: v the sample vector, U the free inputs u_0..u_(Nmax-1), H the Hessian of the cost in U,
f = linear_cost_map @ v its linear term, R_u and Q_y the weights of Eq. (6a) (Wu, Wy: block
diagonal over the horizon), Eu_v and Eu_U (Ey_v, Ey_U) the input (output) tracking errors on v and U.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .plan import Candidate, CondensedQP, Plan, PlannerSetup, QPBounds, SolverEffort, split_input_rows
from .prediction import horizon_maps
from .qp import OSQPProblem, QPSolvers, kkt_refine

__all__ = ["OffsetFreeMPCPlanner", "STATUS_MPC_OPTIMAL", "STATUS_MPC_FALLBACK"]

STATUS_MPC_OPTIMAL = "optimal"
STATUS_MPC_FALLBACK = "fallback: bounds cannot be met, clipped unconstrained plan"


class OffsetFreeMPCPlanner:
    """Eq. (6) prepared once for horizon N_max."""

    def __init__(self, setup: PlannerSetup, Ru: NDArray[np.float64], Qy: NDArray[np.float64]) -> None:
        model, layout, bounds, n_max = setup.model, setup.layout, setup.bounds, setup.n_max
        m, p, nv = model.plant.m, model.plant.p, layout.nv
        self.setup, self.n_max = setup, n_max
        maps = horizon_maps(model, setup.target, layout, bounds, n_max, n_max, terminal=False)
        self.maps = maps
        nU = n_max * m
        plan_of_sample, plan_of_inputs = maps.plan[:, :nv], maps.plan[:, nv:]
        bounded_of_sample, bounded_of_inputs = maps.bounded[:, :nv], maps.bounded[:, nv:]
        self.plan_of_sample, self.plan_of_inputs = plan_of_sample, plan_of_inputs
        self.bounded_of_sample, self.bounded_of_inputs = bounded_of_sample, bounded_of_inputs
        # the tracking errors u_k - u_ref = Eu_v v + Eu_U U and y_k - y_ref = Ey_v v + Ey_U U, k < N_max
        Eu_v = plan_of_sample[:nU] - np.tile(maps.u_ref, (n_max, 1))
        Eu_U = plan_of_inputs[:nU]
        outputs = slice(nU, nU + n_max * p)  # y_0..y_(Nmax-1)
        Ey_v = plan_of_sample[outputs] - np.tile(layout.rsel, (n_max, 1))
        Ey_U = plan_of_inputs[outputs]
        Wu = np.kron(np.eye(n_max), Ru)
        Wy = np.kron(np.eye(n_max), Qy)
        H = 2.0 * (Eu_U.T @ Wu @ Eu_U + Ey_U.T @ Wy @ Ey_U)
        H = 0.5 * (H + H.T)
        self.hessian = H
        self.linear_cost_map = 2.0 * (Eu_U.T @ Wu @ Eu_v + Ey_U.T @ Wy @ Ey_v)  # f = linear_cost_map @ v
        self.hessian_inverse = np.asarray(np.linalg.inv(H), dtype=np.float64)
        self.unconstrained_gain = -self.hessian_inverse @ self.linear_cost_map  # the unconstrained optimum U = K v
        plan_unconstrained = plan_of_sample + plan_of_inputs @ self.unconstrained_gain
        bounded_unconstrained = bounded_of_sample + bounded_of_inputs @ self.unconstrained_gain
        self.candidate = Candidate(
            map=np.ascontiguousarray(np.vstack([plan_unconstrained, bounded_unconstrained, -bounded_unconstrained])),
            limits=np.concatenate([maps.upper, -maps.lower]),
            plan_size=setup.plan_size,
        )
        rows = np.arange(bounded_of_inputs.shape[0])
        general, n_simple, simple_upper, simple_lower = split_input_rows(rows, bounds, n_max, n_max)
        self.exact = CondensedQP(
            hessian=H,
            rows=bounded_of_inputs[general],
            sense=np.zeros(n_simple + general.size, dtype=np.int32),
            bounds=QPBounds(
                upper0=np.concatenate([simple_upper, maps.upper[general]]),
                lower0=np.concatenate([simple_lower, maps.lower[general]]),
                shift=np.ascontiguousarray(np.vstack([np.zeros((n_simple, nv)), -bounded_of_sample[general]])),
            ),
        )
        self._solvers = QPSolvers(exact={n_max: self.exact.solver()})
        if setup.backend == "osqp":
            # factorised once here; the row types never change (no terminal rows)
            self._solvers.osqp = {
                n_max: OSQPProblem(H, bounded_of_inputs, maps.lower, maps.upper, warm_start=setup.warm_start)
            }

    def reset(self) -> None:
        """Nothing carries over between samples of this planner but solver warm starts."""

    def plan(self, sample: NDArray[np.float64], k_star: int) -> Plan:
        """Eq. (6) for the sample vector (K* plays no part: the horizon is N_max)."""
        n_max = self.n_max
        if self.setup.backend == "fast":
            plan = self.candidate.evaluate(sample)
            if plan is not None:
                return Plan(plan, n_max, STATUS_MPC_OPTIMAL, 1, 0)
        effort = SolverEffort()
        if self.setup.backend == "osqp":
            U = self._solve_osqp(sample, effort)
            if U is not None:
                return self._plan(sample, U, STATUS_MPC_OPTIMAL, effort)
        f = self.linear_cost_map @ sample
        upper, lower = self.exact.bounds.at(sample)
        res = self._solvers.exact[n_max].solve(f, upper, lower)
        effort.add(res.iterations)
        if res.x is not None:
            return self._plan(sample, res.x, STATUS_MPC_OPTIMAL, effort)
        U = self.unconstrained_gain @ sample
        bounds = self.setup.bounds
        if bounds.e_is_identity:
            U = np.clip(U, np.tile(bounds.lo_u, n_max), np.tile(bounds.hi_u, n_max))
        return self._plan(sample, U, STATUS_MPC_FALLBACK, effort)

    def _plan(self, sample: NDArray[np.float64], U: NDArray[np.float64], status: str, effort: SolverEffort) -> Plan:
        plan = self.plan_of_sample @ sample + self.plan_of_inputs @ U
        return Plan(plan, self.n_max, status, effort.qps, effort.iterations)

    def _solve_osqp(self, sample: NDArray[np.float64], effort: SolverEffort) -> NDArray[np.float64] | None:
        """OSQP, refined exactly on its active set; None = let DAQP decide."""
        qp = self._solvers.osqp[self.n_max]
        shift = self.bounded_of_sample @ sample
        np.subtract(qp.lower0, shift, out=qp.lower)
        np.subtract(qp.upper0, shift, out=qp.upper)
        f = self.linear_cost_map @ sample
        qp.q[:] = f
        solution = qp.solve()
        effort.add(solution.iterations)
        if not solution.solved:
            return None
        rows = np.arange(self.bounded_of_inputs.shape[0])
        at_upper, at_lower = qp.active_sets(solution.x, solution.y, rows)
        no_equalities = np.zeros((0, self.n_max * self.setup.model.plant.m))
        U = kkt_refine(
            self.hessian_inverse,
            f,
            no_equalities,
            np.zeros(0),
            self.bounded_of_inputs,
            qp.lower,
            qp.upper,
            at_upper,
            at_lower,
        )
        return U
