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
  :class:`controller.qp.OSQPProblem`);
  OSQP's active set is then solved exactly and kept only with a KKT certificate, else (and when
  OSQP reports infeasibility) the probe is decided by DAQP, so that the chosen N never depends on
  ADMM tolerances.

When the set point is outside the output bounds, Problem D is solved for the set point clipped
into them. When no N up to N_max is feasible, or the target still violates a bound (e.g. u_ref
outside the input bounds), the fallback is the least-violation plan: at N = N_max, minimise the terminal output error
sum_{k=Nmax}^{Nmax+n-1} |y_k - y_ref|^2 (plus 1e-6 times the energy, scaled) subject to all bounds;
when even the bounds cannot be met, the least-norm plan at N_max with its inputs clipped to the
bounds. The status says which.
"""

from __future__ import annotations

import numpy as np

from .errors import ModelError, SettingsError
from .model import AugmentedModel, observability_matrix
from .prediction import Bounds, HorizonMaps, Layout, Predictor
from .qp import FEAS_TOL, DenseQP, OSQPProblem, kkt_refine
from .target import TargetCalculator

__all__ = [
    "EnergyOptimalPlanner",
    "STATUS_OPTIMAL",
    "STATUS_TIME_OPTIMAL",
    "STATUS_FALLBACK_TARGET",
    "STATUS_FALLBACK_CLIPPED_TARGET",
    "STATUS_FALLBACK_INFEASIBLE",
    "STATUS_FALLBACK_CLIPPED",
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
STATUS_FALLBACK_CLIPPED = "fallback: bounds cannot be met, clipped least-norm plan at N_max"

_FALLBACK_ENERGY_WEIGHT = 1e-6


class _Horizon:
    """Everything prepared for one horizon N."""

    __slots__ = (
        "N",
        "maps",
        "ln",
        "ln_bounds",
        "n_plan",
        "K",
        "G",
        "Gamma",
        "planV",
        "planU",
        "conV",
        "conU",
        "qp",
        "qp_bmap",
        "qp_b0u",
        "qp_b0l",
        "n_simple",
        "f0",
        "Hinv",
        "in_rows",
    )


class EnergyOptimalPlanner:
    """Problems C and D (or A and B with ``nd = 0``) prepared for every N in [N_min, N_max]."""

    def __init__(
        self,
        aug: AugmentedModel,
        target: TargetCalculator,
        layout: Layout,
        bounds: Bounds,
        R: np.ndarray,
        n_min: int,
        n_max: int,
        backend: str,
        warm_start: bool = True,
        rebuild: bool = False,
    ) -> None:
        plant = aug.plant
        n, m = plant.n, plant.m
        O = observability_matrix(plant.A, plant.C)
        if np.linalg.matrix_rank(O) < n:
            raise ModelError(
                "(C, A): expected an observable pair (terminal equalities y_k = y_ref, "
                f"k = N..N+n-1, must fix x_N) but the observability matrix has rank {np.linalg.matrix_rank(O)} < {n}"
            )
        if n_min * m < n:
            raise SettingsError(
                f"n_min: expected at least n/m = {n / m:g} samples (to reach rest from any state) but found {n_min}"
            )
        self.aug, self.target, self.layout, self.bounds = aug, target, layout, bounds
        self.n, self.m, self.n_min, self.n_max = n, m, n_min, n_max
        self.backend, self.rebuild = backend, rebuild
        self.R = R
        self.Rinv = np.linalg.inv(R)
        self.O = O
        self.n_plan = n_max * m + (n_max + 1) * plant.p
        self.horizons: list[_Horizon | None] = [None] * (n_max + 1)
        self._predictor = Predictor(aug, target, layout, bounds, n_max)
        for N in range(1, n_max + 1):
            if n_min <= N or n_max == N:
                self.horizons[N] = self._prepare(N)
        self._hint: int | None = None
        self._fallback_qp: DenseQP | None = None
        self._osqp = None
        if backend == "osqp":
            self._setup_osqp(warm_start, rebuild)

    def reset(self) -> None:
        """Forget the horizon of the last sample (the search starts from the lower bound again)."""
        self._hint = None

    # ----------------------------------------------------------------- preparation
    def _prepare(self, N: int) -> _Horizon:
        aug, layout, bounds, m, n = self.aug, self.layout, self.bounds, self.m, self.n
        nv = layout.nv
        maps: HorizonMaps = self._predictor.maps(N)
        h = _Horizon()
        h.N, h.maps = N, maps
        Gamma = maps.xN[:, nv:]
        G = maps.x_ref - maps.xN[:, :nv]  # b_N = G v
        Winv = np.kron(np.eye(N), self.Rinv)
        WG = Winv @ Gamma.T
        gram = Gamma @ WG
        if np.linalg.matrix_rank(gram) < n:
            raise ModelError(
                f"(A, B): expected a controllable pair (rest at any target in {N} samples) but "
                f"[A^(N-1) B .. B] has rank {np.linalg.matrix_rank(gram)} < {n}"
            )
        K = WG @ np.linalg.inv(gram)  # least-norm: U = K b
        h.K, h.G, h.Gamma = K, G, Gamma
        h.planV, h.planU = maps.plan[:, :nv], maps.plan[:, nv:]
        h.conV, h.conU = maps.con[:, :nv], maps.con[:, nv:]
        KG = K @ G
        plan_ln = h.planV + h.planU @ KG
        con_ln = h.conV + h.conU @ KG
        h.ln = np.ascontiguousarray(np.vstack([plan_ln, con_ln, -con_ln]))
        h.ln_bounds = np.concatenate([maps.hi, -maps.lo])
        h.n_plan = self.n_plan
        h.Hinv = 0.5 * Winv
        # exact condensed QP: simple bounds on U (E = I) or E rows, then the equalities, then outputs
        rows = maps.free_rows
        n_in_rows = np.count_nonzero(rows < self.n_max * bounds.qu)
        h.in_rows = rows
        if bounds.e_is_identity:
            gen = rows[n_in_rows:]
            n_simple = N * m
        else:
            gen = rows
            n_simple = 0
        A = np.vstack([Gamma, h.conU[gen]])
        sense = np.zeros(n_simple + A.shape[0], dtype=np.int32)
        sense[n_simple : n_simple + n] = 5
        bmap = np.vstack([np.zeros((n_simple, nv)), G, -h.conV[gen]])
        h.qp_bmap = np.ascontiguousarray(bmap)
        h.qp_b0u = np.concatenate([np.tile(bounds.hi_u, N) if n_simple else np.zeros(0), np.zeros(n), maps.hi[gen]])
        h.qp_b0l = np.concatenate([np.tile(bounds.lo_u, N) if n_simple else np.zeros(0), np.zeros(n), maps.lo[gen]])
        h.n_simple = n_simple
        h.f0 = np.zeros(N * m)
        h.qp = DenseQP(2.0 * np.kron(np.eye(N), self.R), A, sense, rebuild=self.rebuild)
        return h

    # ----------------------------------------------------------------- one sample
    def target_ok(self, v: np.ndarray) -> bool:
        """u_ref and y_ref (or F x_ref) inside the bounds: needed for any N to be feasible."""
        h = self.horizons[self.n_max]
        b = self.bounds
        u_ref = h.maps.u_ref @ v
        Eu = b.E @ u_ref
        if np.any(Eu > b.hi_u + FEAS_TOL) or np.any(Eu < b.lo_u - FEAS_TOL):
            return False
        x_ref = h.maps.x_ref @ v
        if b.F is None:
            y = self.aug.plant.C @ x_ref + self.aug.Cd @ (self.layout.dsel @ v)
        else:
            y = b.F @ x_ref
        return bool(np.all(y <= b.hi_y + FEAS_TOL) and np.all(y >= b.lo_y - FEAS_TOL))

    def plan(self, v: np.ndarray, k_star: int) -> tuple[np.ndarray, int, str, int, int]:
        """(plan vector [u_plan; y_plan], N, status, QPs solved, solver iterations) for sample vector v."""
        N0 = k_star if k_star > self.n_min else self.n_min
        if self.n_max < N0:
            N0 = self.n_max
        if self.backend == "fast":
            h = self.horizons[N0]
            c = h.ln @ v
            if (c[h.n_plan :] <= h.ln_bounds).all():
                self._hint = None
                return c, N0, STATUS_OPTIMAL, 1, 0
        return self._search(v, N0)

    def _search(self, v: np.ndarray, N0: int):
        self.qps = 0
        self.iters = 0
        clipped = False
        if not self.target_ok(v):
            v, clipped = self._clip_set_point(v)
            if not clipped or not self.target_ok(v):
                self._hint = None
                plan, status = self._fallback(v, STATUS_FALLBACK_TARGET)
                return plan, self.n_max, status, self.qps, self.iters
        found: dict[int, np.ndarray] = {}

        def feasible(N: int) -> bool:
            plan = self._probe(N, v)
            if plan is not None:
                found[N] = plan
                return True
            return False

        lo = N0
        best = N0 if feasible(N0) else None
        if best is None:
            hi = None
            hint = self._hint
            if hint is not None and lo < hint <= self.n_max:
                if feasible(hint):
                    hi = hint
                else:
                    lo = hint
            if hi is None:
                if lo < self.n_max and feasible(self.n_max):
                    hi = self.n_max
            if hi is not None:
                if hi - 1 > lo:
                    if feasible(hi - 1):
                        hi = hi - 1
                        while hi - lo > 1:
                            mid = (lo + hi) // 2
                            if feasible(mid):
                                hi = mid
                            else:
                                lo = mid
                best = hi
        if best is None:
            self._hint = None
            plan, status = self._fallback(v, STATUS_FALLBACK_INFEASIBLE)
            return plan, self.n_max, status, self.qps, self.iters
        self._hint = best - 1 if best > N0 else None
        if clipped:
            status = STATUS_FALLBACK_CLIPPED_TARGET
        else:
            status = STATUS_OPTIMAL if best == N0 else STATUS_TIME_OPTIMAL
        return found[best], best, status, self.qps, self.iters

    def _clip_set_point(self, v: np.ndarray) -> tuple[np.ndarray, bool]:
        """A copy of v with y_ref clipped into the output bounds (only when the bounds are on y)."""
        b = self.bounds
        if b.F is not None:
            return v, False
        sl = self.layout.sl_r
        y_ref = v[sl]
        if self.aug.nd:
            shift = self.aug.Cd @ (self.layout.dsel @ v)
        else:
            shift = 0.0
        clipped = np.clip(y_ref, b.lo_y - shift, b.hi_y - shift) if np.ndim(shift) else np.clip(y_ref, b.lo_y, b.hi_y)
        if np.array_equal(clipped, y_ref):
            return v, False
        w = v.copy()
        w[sl] = clipped
        return w, True

    def feasible(self, v: np.ndarray, N: int) -> bool:
        """Exact feasibility of Problem C at horizon N for sample vector v (target check and DAQP)."""
        if not self.target_ok(v):
            return False
        self.qps = self.iters = 0
        return self._probe_daqp(self.horizons[N], v) is not None

    def _probe(self, N: int, v: np.ndarray) -> np.ndarray | None:
        """The plan of Problem C at horizon N, or None when it is infeasible (exact decision)."""
        h = self.horizons[N]
        if self.backend == "fast":
            self.qps += 1
            c = h.ln @ v
            if (c[h.n_plan :] <= h.ln_bounds).all():
                return c[: h.n_plan]
        if self.backend == "osqp":
            U = self._probe_osqp(h, v)
            if U is not None:
                return h.planV @ v + h.planU @ U
        return self._probe_daqp(h, v)

    def _probe_daqp(self, h: _Horizon, v: np.ndarray) -> np.ndarray | None:
        bmap_v = h.qp_bmap @ v
        res = h.qp.solve(h.f0, h.qp_b0u + bmap_v, h.qp_b0l + bmap_v)
        self.qps += 1
        self.iters += res.iterations
        if res.x is None:
            return None
        return h.planV @ v + h.planU @ res.x

    def _setup_osqp(self, warm_start: bool, rebuild: bool) -> None:
        """One OSQP problem per horizon N, set up and factorised here, each on the condensed QP of
        that N (the rows of its DAQP problem): its n terminal equalities Gamma_N U = b_N first
        (always l == u), then the free bound rows (inputs k < N, outputs k = 1..N-1; finite
        l < u with fixed gaps). A sample changes only q, l, u of the object of the N probed, never
        a row's type, so nothing is refactorised after this (see :class:`controller.qp.OSQPProblem`);
        each object is warm-started from its own last solution."""
        self._osqp = {}
        for h in self.horizons:
            if h is None:
                continue
            rows = h.in_rows
            A = np.vstack([h.Gamma, h.conU[rows]])
            l = np.concatenate([np.zeros(self.n), h.maps.lo[rows]])
            u = np.concatenate([np.zeros(self.n), h.maps.hi[rows]])
            qp = OSQPProblem(2.0 * np.kron(np.eye(h.N), self.R), A, l, u, warm_start=warm_start, rebuild=rebuild)
            if not rebuild:
                qp.setup()
            self._osqp[h.N] = qp

    def _probe_osqp(self, h: _Horizon, v: np.ndarray) -> np.ndarray | None:
        """OSQP solve at N, refined exactly on its active set; None = let DAQP decide."""
        qp = self._osqp[h.N]
        n = self.n
        rows = h.in_rows
        b = h.G @ v
        conV_v = h.conV[rows] @ v
        lo, hi = h.maps.lo[rows] - conV_v, h.maps.hi[rows] - conV_v
        qp.l[:n] = b
        qp.u[:n] = b
        qp.l[n:] = lo
        qp.u[n:] = hi
        z, y, status, iters = qp.solve()
        self.qps += 1
        self.iters += iters
        if status not in (1, 2):  # solved / solved inaccurate; infeasible etc. -> exact check
            return None
        act_hi, act_lo = qp.active_sets(z, y, np.arange(n, n + rows.size))
        return kkt_refine(h.Hinv, h.f0, h.Gamma, b, h.conU[rows], lo, hi, act_hi, act_lo)

    def osqp_problems(self) -> dict:
        """The OSQP problems by horizon N (backend ``osqp``), for diagnostics and tests."""
        return dict(self._osqp or {})

    def _fallback(self, v: np.ndarray, status: str) -> tuple[np.ndarray, str]:
        h = self.horizons[self.n_max]
        if self._fallback_qp is None:
            OG = self.O @ h.Gamma
            W = np.kron(np.eye(self.n_max), self.R)
            scale = max(np.trace(OG.T @ OG) / W.shape[0], 1e-300)
            H = 2.0 * (OG.T @ OG + _FALLBACK_ENERGY_WEIGHT * scale * W)
            rows = np.arange(h.conU.shape[0])
            if self.bounds.e_is_identity:
                gen = rows[self.n_max * self.bounds.qu :]
                n_simple = self.n_max * self.m
            else:
                gen, n_simple = rows, 0
            self._fb = (OG, gen, n_simple)
            self._fallback_qp = DenseQP(H, h.conU[gen], np.zeros(n_simple + gen.size, dtype=np.int32))
        OG, gen, n_simple = self._fb
        f = -2.0 * OG.T @ (self.O @ (h.G @ v))
        conV_v = h.conV[gen] @ v
        bu = np.concatenate(
            [np.tile(self.bounds.hi_u, self.n_max) if n_simple else np.zeros(0), h.maps.hi[gen] - conV_v]
        )
        bl = np.concatenate(
            [np.tile(self.bounds.lo_u, self.n_max) if n_simple else np.zeros(0), h.maps.lo[gen] - conV_v]
        )
        res = self._fallback_qp.solve(f, bu, bl)
        self.qps += 1
        self.iters += res.iterations
        if res.x is not None:
            return h.planV @ v + h.planU @ res.x, status
        U = h.K @ (h.G @ v)
        if self.bounds.e_is_identity:
            U = np.clip(U, np.tile(self.bounds.lo_u, self.n_max), np.tile(self.bounds.hi_u, self.n_max))
        return h.planV @ v + h.planU @ U, STATUS_FALLBACK_CLIPPED
