"""Offset-free EOMPC (Problems C and D, Eq. 10-12) and EOMPC (Problems A and B, Eq. 7-9).

Problem C for a horizon N: minimise sum u_k' R u_k over u_0..u_(Nmax-1), subject to the augmented
dynamics from (x^, d^), bounds on E u_k and on y_k (or F x_k), the terminal equalities
y_k = y_ref for k = N..N+n-1 and u_k = u_ref for k >= N, with (x_ref, u_ref) from Eq. (5).
With u_k = u_ref after N, the output equalities are equivalent to x_N = x_ref when (C, A) is
observable (checked), and that is how they are imposed: n equality rows Gamma_N U = b_N.
Problem D: the smallest feasible N in [max(K*, N_min), N_max]. EOMPC is the same with no
disturbance state (Eq. 5 with d = 0, which gives u_ref = 0 for the integrating plants of Eq. 7h).

How it is solved (``backend``):
- ``fast``: for each N the least-norm solution U = K_N b_N of the equality rows alone is prepared
  as one matrix on the sample vector v; if that candidate satisfies every bound (one
  matrix-vector product and one comparison) it is the QP optimum, and since feasibility is
  monotone in N, at N = max(K*, N_min) it is the answer. Only when a bound binds is the exact
  condensed QP solved (DAQP), with a search over N (hint from the previous sample, then bisection).
- ``daqp``: the same search, every probe an exact DAQP solve.
- ``osqp``: every probe an OSQP solve of the condensed QP of that N, one OSQP problem per horizon,
  each set up and factorised once at construction with its row types fixed (terminal rows always
  equalities), so a sample changes only vectors and nothing is refactorised (see
  :class:`controller.qp.OSQPProblem`); OSQP's active set is then solved exactly and kept only with
  a KKT certificate, else (and when OSQP reports infeasibility) the probe is decided by DAQP, so
  that the chosen N never depends on ADMM tolerances.

When the set point is outside the output bounds, Problem D is solved for the set point clipped
into them. When no N up to N_max is feasible, or the target still violates a bound (e.g. u_ref
outside the input bounds), the fallback is the least-violation plan of :mod:`controller.fallback`.
The status says which.

Glossary: v the sample vector, U the free inputs, N the horizon, K* the remaining requested motion
time (samples), Gamma_N and b_N the terminal equalities (see :mod:`controller.horizon`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .errors import ModelError, SettingsError
from .fallback import LeastViolation
from .horizon import Horizon, prepare_horizon
from .model import observability_matrix
from .plan import Plan, PlannerSetup, SolverEffort
from .prediction import Predictor
from .qp import FEAS_TOL, OSQPProblem, QPSolvers, kkt_refine

__all__ = [
    "EnergyOptimalPlanner",
    "smallest_feasible",
    "STATUS_OPTIMAL",
    "STATUS_TIME_OPTIMAL",
    "STATUS_FALLBACK_TARGET",
    "STATUS_FALLBACK_CLIPPED_TARGET",
    "STATUS_FALLBACK_INFEASIBLE",
]

STATUS_OPTIMAL = "optimal"
"""N = max(K*, N_min) is feasible: the requested motion time is kept with minimum energy."""
STATUS_TIME_OPTIMAL = "time-optimal"
"""The requested time is too short: N > max(K*, N_min) is the smallest feasible horizon (achieved
motion time N dt), energy-optimal for that N."""
STATUS_FALLBACK_CLIPPED_TARGET = "fallback: set point outside the output bounds, clipped to them"
"""y_ref is outside [y_min, y_max]: Problem D is solved for the nearest admissible set point."""
STATUS_FALLBACK_TARGET = "fallback: target outside bounds, least-violation plan"
STATUS_FALLBACK_INFEASIBLE = "fallback: no feasible N <= N_max, least-violation plan"


def smallest_feasible(feasible: Callable[[int], bool], lowest: int, highest: int, hint: int | None) -> int | None:
    """The smallest N in [lowest, highest] with ``feasible(N)`` (feasibility is monotone in N), or None.

    Probes in this order: ``lowest``; the ``hint`` (the previous sample's N - 1, as the horizon
    counts down by one per sample); else ``highest``; then the one below the feasible upper end
    found, and only when that is feasible too, bisection.
    """
    if feasible(lowest):
        return lowest
    lo, hi = lowest, None
    if hint is not None and lo < hint <= highest:
        if feasible(hint):
            hi = hint
        else:
            lo = hint
    if hi is None and lo < highest and feasible(highest):
        hi = highest
    if hi is None:
        return None
    if hi - 1 > lo and feasible(hi - 1):
        hi = hi - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if feasible(mid):
                hi = mid
            else:
                lo = mid
    return hi


def moving_floor(n_min: int, n_min_moving: int | None, n: int, m: int) -> int:
    """The shortest horizon while a move is active (K* > 0): ``n_min_moving`` raised to n/m (an input
    delay adds states: "as short as the model allows"), or ``n_min`` when it is None."""
    return n_min if n_min_moving is None else max(n_min_moving, -(-n // m))


class EnergyOptimalPlanner:
    """Problems C and D (or A and B with ``nd = 0``) prepared for every N in [N_min, N_max]."""

    def __init__(
        self, setup: PlannerSetup, R: NDArray[np.float64], n_min: int, n_min_moving: int | None = None
    ) -> None:
        plant = setup.model.plant
        n, m, n_max = plant.n, plant.m, setup.n_max
        observability = observability_matrix(plant.A, plant.C)
        if np.linalg.matrix_rank(observability) < n:
            raise ModelError(
                "(C, A): expected an observable pair (terminal equalities y_k = y_ref, "
                f"k = N..N+n-1, must fix x_N) but the observability matrix has rank "
                f"{np.linalg.matrix_rank(observability)} < {n}"
            )
        if n_min * m < n:
            raise SettingsError(
                f"n_min: expected at least n/m = {n / m:g} samples (to reach rest from any state) but found {n_min}"
            )
        n_min_moving = moving_floor(n_min, n_min_moving, n, m)
        self.setup, self.n_min, self.n_max = setup, n_min, n_max
        self.n_min_moving = n_min_moving
        self.n_low = min(n_min, n_min_moving)
        """The shortest horizon prepared."""
        predictor = Predictor(setup.model, setup.target, setup.layout, setup.bounds, n_max)
        self.horizons: dict[int, Horizon] = {
            N: prepare_horizon(setup, predictor, R, N) for N in range(1, n_max + 1) if self.n_low <= N or n_max == N
        }
        self._fallback = LeastViolation(setup, self.horizons[n_max], observability, R)
        self._solvers = QPSolvers(exact={N: h.exact.solver() for N, h in self.horizons.items()})
        if setup.backend == "osqp":
            self._solvers.osqp = {N: _osqp_problem(h, R, n, setup.warm_start) for N, h in self.horizons.items()}
        self._hint: int | None = None
        # the fast path of every sample, looked up once
        self._fast = setup.backend == "fast"
        self._candidates = {N: h.candidate for N, h in self.horizons.items()}

    def reset(self) -> None:
        """Forget the horizon of the last sample (the search starts from the lower bound again)."""
        self._hint = None

    # ----------------------------------------------------------------- one sample
    def target_ok(self, sample: NDArray[np.float64]) -> bool:
        """u_ref and y_ref (or F x_ref) inside the bounds: needed for any N to be feasible."""
        maps = self.horizons[self.n_max].maps
        bounds, model = self.setup.bounds, self.setup.model
        Eu_ref = bounds.E @ (maps.u_ref @ sample)
        if np.any(Eu_ref > bounds.hi_u + FEAS_TOL) or np.any(Eu_ref < bounds.lo_u - FEAS_TOL):
            return False
        x_ref = maps.x_ref @ sample
        if bounds.F is not None:
            y_target = bounds.F @ x_ref
        else:
            y_target = model.plant.C @ x_ref + model.Cd @ (self.setup.layout.dsel @ sample)
        return bool(np.all(y_target <= bounds.hi_y + FEAS_TOL) and np.all(y_target >= bounds.lo_y - FEAS_TOL))

    def plan(self, sample: NDArray[np.float64], k_star: int) -> Plan:
        """Problem D for the sample vector: the plan of the smallest feasible N >= max(K*, N_min), with
        ``n_min_moving`` in place of N_min while a move is active (K* > 0)."""
        lowest = self.n_min_moving if k_star > 0 else self.n_min
        N0 = k_star if k_star > lowest else lowest
        if self.n_max < N0:
            N0 = self.n_max
        if self._fast:
            plan = self._candidates[N0].evaluate(sample)
            if plan is not None:
                self._hint = None
                return Plan(plan, N0, STATUS_OPTIMAL, 1, 0)
        return self._search(sample, N0)

    def _search(self, sample: NDArray[np.float64], N0: int) -> Plan:
        effort = SolverEffort()
        clipped = False
        if not self.target_ok(sample):
            sample, clipped = self._clip_set_point(sample)
            if not clipped or not self.target_ok(sample):
                self._hint = None
                return self._fallback.plan(sample, STATUS_FALLBACK_TARGET, effort)
        found: dict[int, NDArray[np.float64]] = {}

        def feasible(N: int) -> bool:
            plan = self._probe(N, sample, effort)
            if plan is not None:
                found[N] = plan
            return plan is not None

        best = smallest_feasible(feasible, N0, self.n_max, self._hint)
        if best is None:
            self._hint = None
            return self._fallback.plan(sample, STATUS_FALLBACK_INFEASIBLE, effort)
        self._hint = best - 1 if best > N0 else None
        status = STATUS_OPTIMAL if best == N0 else STATUS_TIME_OPTIMAL
        if clipped:
            status = STATUS_FALLBACK_CLIPPED_TARGET
        return Plan(found[best], best, status, effort.qps, effort.iterations)

    def _clip_set_point(self, sample: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
        """A copy of the sample with y_ref clipped into the output bounds (only when the bounds are on y)."""
        bounds, layout, model = self.setup.bounds, self.setup.layout, self.setup.model
        if bounds.F is not None:
            return sample, False
        y_ref = sample[layout.sl_r]
        if model.nd:
            shift = model.Cd @ (layout.dsel @ sample)
            clipped = np.clip(y_ref, bounds.lo_y - shift, bounds.hi_y - shift)
        else:
            clipped = np.clip(y_ref, bounds.lo_y, bounds.hi_y)
        if np.array_equal(clipped, y_ref):
            return sample, False
        moved = sample.copy()
        moved[layout.sl_r] = clipped
        return moved, True

    def feasible(self, sample: NDArray[np.float64], N: int) -> bool:
        """Exact feasibility of Problem C at horizon N for the sample vector (target check and DAQP)."""
        return self.target_ok(sample) and self._probe_exact(self.horizons[N], sample, SolverEffort()) is not None

    def _probe(self, N: int, sample: NDArray[np.float64], effort: SolverEffort) -> NDArray[np.float64] | None:
        """The plan of Problem C at horizon N, or None when it is infeasible (exact decision)."""
        h = self.horizons[N]
        backend = self.setup.backend
        if backend == "fast":
            effort.add()
            plan = h.candidate.evaluate(sample)
            if plan is not None:
                return plan
        if backend == "osqp":
            U = self._probe_osqp(h, sample, effort)
            if U is not None:
                return h.plan_of_sample @ sample + h.plan_of_inputs @ U
        return self._probe_exact(h, sample, effort)

    def _probe_exact(self, h: Horizon, sample: NDArray[np.float64], effort: SolverEffort) -> NDArray[np.float64] | None:
        upper, lower = h.exact.bounds.at(sample)
        res = self._solvers.exact[h.N].solve(h.linear_cost, upper, lower)
        effort.add(res.iterations)
        if res.x is None:
            return None
        return h.plan_of_sample @ sample + h.plan_of_inputs @ res.x

    def _probe_osqp(self, h: Horizon, sample: NDArray[np.float64], effort: SolverEffort) -> NDArray[np.float64] | None:
        """OSQP solve at N, refined exactly on its active set; None = let DAQP decide."""
        qp = self._solvers.osqp[h.N]
        n = self.setup.model.n
        rows = h.free_rows
        b_N = h.terminal_rhs @ sample
        shift = h.bounded_of_sample[rows] @ sample
        lower, upper = h.maps.lower[rows] - shift, h.maps.upper[rows] - shift
        qp.lower[:n] = b_N
        qp.upper[:n] = b_N
        qp.lower[n:] = lower
        qp.upper[n:] = upper
        solution = qp.solve()
        effort.add(solution.iterations)
        if not solution.solved:  # infeasible, unfinished etc.: the exact check decides
            return None
        at_upper, at_lower = qp.active_sets(solution.x, solution.y, np.arange(n, n + rows.size))
        return kkt_refine(
            h.hessian_inverse,
            h.linear_cost,
            h.terminal_rows,
            b_N,
            h.bounded_of_inputs[rows],
            lower,
            upper,
            at_upper,
            at_lower,
        )


def _osqp_problem(h: Horizon, R: NDArray[np.float64], n: int, warm_start: bool) -> OSQPProblem:
    """The OSQP problem of horizon N, set up and factorised here, on the condensed QP of that N: its n
    terminal equalities Gamma_N U = b_N first (always lower == upper), then the free bound rows
    (inputs k < N, outputs k = 1..N-1; finite lower < upper with fixed gaps). A sample changes only
    q and the bounds, never a row's type, so nothing is refactorised after this; each object is
    warm-started from its own last solution."""
    rows = h.free_rows
    return OSQPProblem(
        np.asarray(2.0 * np.kron(np.eye(h.N), R), dtype=np.float64),
        np.vstack([h.terminal_rows, h.bounded_of_inputs[rows]]),
        np.concatenate([np.zeros(n), h.maps.lower[rows]]),
        np.concatenate([np.zeros(n), h.maps.upper[rows]]),
        warm_start=warm_start,
    )
