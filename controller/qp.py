"""QP solver backends behind one small interface.

``DenseQP``: the exact dense active-set solver DAQP on a condensed QP
    minimize 1/2 U' H U + f' U  s.t.  bl <= [U; A U] <= bu  (rows with ``sense`` 5 are equalities),
set up once (its factorisation is kept) and then only ``f`` and the bounds change per solve.

``OSQPProblem``: OSQP on a condensed QP, set up and factorised once (EOMPC: one problem per horizon
N, each with its row types fixed); a sample changes only ``q``, ``l`` and ``u``, no row changes type
and adaptive rho is off, so nothing is refactorised after set-up. (The sparse state-and-input formulation
was tried first: OSQP needed thousands of iterations on it for this long-horizon integrating plant,
the condensed one converges in about a hundred.)
OSQP's answer is made exact by :func:`kkt_refine`: the active set OSQP identifies is solved exactly
and accepted only with a primal and dual (KKT) certificate; otherwise the caller asks DAQP.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np
import osqp
import scipy.sparse as sp

__all__ = ["DenseQP", "QPResult", "OSQPProblem", "kkt_refine", "FEAS_TOL", "DAQP_PRIMAL_TOL"]

FEAS_TOL = 1e-9
"""Absolute tolerance (constraint units: A, m) of every feasibility certificate in this package."""

DAQP_PRIMAL_TOL = 1e-10
"""DAQP primal tolerance (its default 1e-6 would accept micrometre violations of position bounds)."""

DAQP_ITER_LIMIT = 2000
"""DAQP iteration cap (its default is 10000); reaching it counts as "no solution" (fallback)."""

EXIT_OPTIMAL = (1, 2)  # DAQP: 1 optimal, 2 soft optimal

OSQP_INFTY = 1e30
OSQP_RHO = 0.03
"""OSQP's (fixed: adaptive rho off) step size of the inequality rows; equality rows get 1e3 times it."""
OSQP_MAX_ITER = 1000


@dataclass(frozen=True, eq=False)
class QPResult:
    """Result of one QP solve: ``x`` is None when infeasible (or the solver failed)."""

    x: np.ndarray | None
    iterations: int
    exitflag: int


class DenseQP:
    """A condensed QP solved by DAQP. ``n_simple`` leading entries of the bounds are simple bounds
    on U, the rest belong to the rows of ``A``; ``sense`` marks equalities (5).

    With ``rebuild=True`` every solve sets the problem up from scratch (``daqp.solve``), the naive
    baseline of the benchmark.
    """

    def __init__(self, H: np.ndarray, A: np.ndarray, sense: np.ndarray, *, rebuild: bool = False) -> None:
        self.H = np.ascontiguousarray(H, dtype=float)
        self.A = np.ascontiguousarray(A, dtype=float)
        self.sense = np.ascontiguousarray(sense, dtype=np.int32)
        self.rebuild = rebuild
        self._model: daqp.Model | None = None

    def solve(self, f: np.ndarray, bu: np.ndarray, bl: np.ndarray) -> QPResult:
        if self.rebuild:
            x, _, flag, info = daqp.solve(
                self.H, f, self.A, bu, bl, self.sense, primal_tol=DAQP_PRIMAL_TOL, iter_limit=DAQP_ITER_LIMIT
            )
        else:
            if self._model is None:
                model = daqp.Model()
                model.setup(self.H, f, self.A, bu, bl, self.sense)
                settings = model.settings
                settings["primal_tol"] = DAQP_PRIMAL_TOL
                settings["iter_limit"] = DAQP_ITER_LIMIT
                model.settings = settings
                self._model = model
            else:
                self._model.update(f=f, bupper=bu, blower=bl, sense=self.sense)
            x, _, flag, info = self._model.solve()
        iterations = int(info["iterations"])
        if flag in EXIT_OPTIMAL:
            return QPResult(np.array(x, dtype=float), iterations, int(flag))
        return QPResult(None, iterations, int(flag))


def kkt_refine(
    Hinv: np.ndarray,
    f: np.ndarray,
    A_eq: np.ndarray,
    b_eq: np.ndarray,
    A_in: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    active_hi: np.ndarray,
    active_lo: np.ndarray,
    tol: float = FEAS_TOL,
) -> np.ndarray | None:
    """Exact solution of min 1/2 U'HU + f'U s.t. A_eq U = b_eq, lo <= A_in U <= hi for a guessed
    active set (rows of A_in at hi / at lo), or None when the guess fails the KKT certificate
    (primal feasibility within ``tol`` and multipliers of the right sign)."""
    idx_hi = np.flatnonzero(active_hi)
    idx_lo = np.flatnonzero(active_lo)
    A_act = np.vstack([A_eq, A_in[idx_hi], A_in[idx_lo]])
    b_act = np.concatenate([b_eq, hi[idx_hi], lo[idx_lo]])
    if A_act.shape[0] == 0:
        U = -Hinv @ f
        mu = np.zeros(0)
    else:
        # H U + f = A_act' mu  ->  U = Hinv (A_act' mu - f),  A_act U = b_act
        AH = A_act @ Hinv
        S = AH @ A_act.T
        try:
            mu = np.linalg.solve(S, b_act + AH @ f)
        except np.linalg.LinAlgError:
            return None
        U = Hinv @ (A_act.T @ mu - f)
    n_eq, n_hi = A_eq.shape[0], idx_hi.size
    mu_hi, mu_lo = mu[n_eq : n_eq + n_hi], mu[n_eq + n_hi :]
    scale = 1.0 + (np.abs(mu).max() if mu.size else 0.0)
    if np.any(mu_hi > 1e-9 * scale) or np.any(mu_lo < -1e-9 * scale):
        return None
    c = A_in @ U
    if np.any(c > hi + tol) or np.any(c < lo - tol):
        return None
    if A_eq.shape[0] and np.any(np.abs(A_eq @ U - b_eq) > tol * 1e-3):
        return None
    return U


class OSQPProblem:
    """OSQP on a condensed QP of fixed structure: minimise 1/2 U'PU + q'U s.t. l <= A U <= u.

    Set up (and its KKT matrix factorised) once; a solve changes only ``q``, ``l`` and ``u``, and
    never the type OSQP gives a row. With its per-row step size (``rho_is_vec``) OSQP classifies the
    rows from the scaled bounds, loose (both infinite), equality (u - l < 1e-4) or inequality, and
    refactorises the KKT matrix whenever an update of l or u changes a class; so the callers keep,
    per object, the same rows with l == u, the same infinite bounds and the same gaps u - l (the
    EOMPC planner: one object per horizon N, its terminal rows always equalities).
    :attr:`type_changes` counts the updates that would break that (tests require 0). Adaptive rho
    is off (``adaptive_rho=False``): each of its rho updates is a numerical refactorisation too;
    so :attr:`factorisations` stays at the count of set-ups.
    ``rebuild=True`` sets the solver up again at every solve (the naive baseline).
    """

    def __init__(
        self,
        P: np.ndarray,
        A: np.ndarray,
        l: np.ndarray,
        u: np.ndarray,
        *,
        warm_start: bool,
        rebuild: bool,
        rho: float = OSQP_RHO,
    ) -> None:
        self._P_dense = np.ascontiguousarray(P)
        self.P = sp.triu(sp.csc_matrix(P), format="csc")
        self.A = sp.csc_matrix(A)
        self.A_dense = np.ascontiguousarray(A)
        self.q = np.zeros(P.shape[0])
        self.l0, self.u0 = np.array(l, dtype=float), np.array(u, dtype=float)
        self.l, self.u = self.l0.copy(), self.u0.copy()
        self.settings = dict(
            verbose=False,
            polishing=False,
            eps_abs=1e-6,
            eps_rel=1e-6,
            max_iter=OSQP_MAX_ITER,
            rho=rho,
            rho_is_vec=True,
            adaptive_rho=False,
            warm_starting=warm_start,
            check_termination=10,
        )
        self.rebuild = rebuild
        self._solver: osqp.OSQP | None = None
        self._pattern: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.rho_updates = 0
        self.setups = 0
        self.type_changes = 0
        self.solves = 0

    @property
    def factorisations(self) -> int:
        """Numerical KKT factorisations so far: one per set-up, one per rho update (none with
        adaptive rho off); an update changing a row type would be one more (see :attr:`type_changes`)."""
        return self.setups + self.rho_updates + self.type_changes

    def setup(self) -> None:
        """Set up and factorise now (otherwise done by the first solve)."""
        l = np.maximum(self.l, -OSQP_INFTY)
        u = np.minimum(self.u, OSQP_INFTY)
        solver = osqp.OSQP()
        solver.setup(self.P, self.q, self.A, l, u, **self.settings)
        self._solver = solver
        self.setups += 1
        if self._pattern is None:
            self._pattern = _row_pattern(l, u)

    def solve(self) -> tuple[np.ndarray, np.ndarray, int, int]:
        """Solve with the current q, l, u; returns (U, duals y, status_val, iterations)."""
        if self._solver is None or self.rebuild:
            if self.rebuild and self._solver is not None:  # naive baseline: the matrices again too
                self.P = sp.triu(sp.csc_matrix(self._P_dense), format="csc")
                self.A = sp.csc_matrix(self.A_dense)
            self.setup()
        else:
            l = np.maximum(self.l, -OSQP_INFTY)
            u = np.minimum(self.u, OSQP_INFTY)
            if not _same_pattern(self._pattern, l, u):
                self.type_changes += 1
            self._solver.update(q=self.q, l=l, u=u)
        res = self._solver.solve(raise_error=False)
        self.solves += 1
        self.rho_updates += int(res.info.rho_updates)
        if res.info.status_val not in (1, 2) and self.settings["warm_starting"]:
            # an infeasible / unfinished iterate is a poor start for the next solve of this N
            self._solver.warm_start(x=np.zeros(self.q.size), y=np.zeros(self.l.size))
        return res.x, res.y, int(res.info.status_val), int(res.info.iter)

    def active_sets(self, U: np.ndarray, y: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """OSQP's guess of the rows at their upper / lower bound (the rule of OSQP's own polish)."""
        AU = self.A_dense[rows] @ U
        yr = y[rows]
        return (self.u[rows] - AU) < yr, (AU - self.l[rows]) < -yr


def _row_pattern(l: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What OSQP's row classes depend on: rows with l == u, infinite bounds, and the finite gaps u - l."""
    eq = l == u
    inf_l, inf_u = l <= -OSQP_INFTY, u >= OSQP_INFTY
    gap = np.where(inf_l | inf_u, 0.0, u - l)
    return eq, np.stack([inf_l, inf_u]), gap


def _same_pattern(pattern, l: np.ndarray, u: np.ndarray) -> bool:
    eq0, inf0, gap0 = pattern
    eq, inf, gap = _row_pattern(l, u)
    return (
        np.array_equal(eq, eq0)
        and np.array_equal(inf, inf0)
        and bool(np.all(np.abs(gap - gap0) <= 1e-9 * (1.0 + np.abs(gap0))))
    )
