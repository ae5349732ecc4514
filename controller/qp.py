"""QP solver backends behind one small interface.

``DenseQP``: the exact dense active-set solver DAQP on a condensed QP
    minimize 1/2 U' H U + f' U  s.t.  lower <= [U; A U] <= upper  (rows with ``sense`` 5 are equalities),
set up once (its factorisation is kept) and then only ``f`` and the bounds change per solve.

``OSQPProblem``: OSQP on a condensed QP, set up and factorised once (EOMPC: one problem per horizon
N, each with its row types fixed); a sample changes only ``q``, ``lower`` and ``upper``, no row changes
type and adaptive rho is off, so nothing is refactorised after set-up. (The condensed form is used
because OSQP needs far more iterations on the sparse state-and-input form of this long-horizon
integrating plant.) OSQP's answer is made exact by :func:`kkt_refine`: the active set OSQP identifies
is solved exactly and accepted only with a primal and dual (KKT) certificate; otherwise the caller
asks DAQP.

Glossary: U the free inputs (the QP's variable), H the Hessian and f the linear term of the cost,
A the constraint rows, P and q OSQP's names for H and f.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import daqp
import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = [
    "DenseQP",
    "QPResult",
    "OSQPProblem",
    "OSQPSolution",
    "QPSolvers",
    "kkt_refine",
    "FEAS_TOL",
    "DAQP_PRIMAL_TOL",
]

FEAS_TOL = 1e-9
"""Absolute tolerance (constraint units: A, m) of every feasibility certificate in this package."""

DAQP_PRIMAL_TOL = 1e-10
"""DAQP primal tolerance (its default 1e-6 would accept micrometre violations of position bounds)."""

DAQP_ITER_LIMIT = 2000
"""DAQP iteration cap (its default is 10000); reaching it counts as "no solution" (fallback)."""

DAQP_OPTIMAL = (1, 2)  # DAQP exit flags: 1 optimal, 2 soft optimal
OSQP_SOLVED = (1, 2)  # OSQP status values: 1 solved, 2 solved inaccurate

OSQP_INFTY = 1e30
OSQP_RHO = 0.03
"""OSQP's (fixed: adaptive rho off) step size of the inequality rows; equality rows get 1e3 times it."""
OSQP_MAX_ITER = 1000


@dataclass(frozen=True, eq=False)
class QPResult:
    """Result of one DAQP solve: ``x`` is None when infeasible (or the solver failed)."""

    x: NDArray[np.float64] | None
    iterations: int
    exitflag: int


class DenseQP:
    """A condensed QP solved by DAQP. The leading entries of the bounds beyond the rows of ``A`` are
    simple bounds on U; ``sense`` marks equalities (5)."""

    def __init__(self, H: NDArray[np.float64], A: NDArray[np.float64], sense: NDArray[np.int32]) -> None:
        self.H = np.ascontiguousarray(H, dtype=float)
        self.A = np.ascontiguousarray(A, dtype=float)
        self.sense = np.ascontiguousarray(sense, dtype=np.int32)
        self._model: Any = None  # daqp.Model, set up by the first solve

    def solve(self, f: NDArray[np.float64], upper: NDArray[np.float64], lower: NDArray[np.float64]) -> QPResult:
        if self._model is None:
            model = daqp.Model()
            model.setup(self.H, f, self.A, upper, lower, self.sense)
            settings = model.settings
            settings["primal_tol"] = DAQP_PRIMAL_TOL
            settings["iter_limit"] = DAQP_ITER_LIMIT
            model.settings = settings
            self._model = model
        else:
            self._model.update(f=f, bupper=upper, blower=lower, sense=self.sense)
        x, _, flag, info = self._model.solve()
        return self._result(x, flag, info)

    @staticmethod
    def _result(x: Any, flag: Any, info: Any) -> QPResult:
        iterations = int(info["iterations"])
        if flag in DAQP_OPTIMAL:
            return QPResult(np.array(x, dtype=float), iterations, int(flag))
        return QPResult(None, iterations, int(flag))


def kkt_refine(
    H_inv: NDArray[np.float64],
    f: NDArray[np.float64],
    A_eq: NDArray[np.float64],
    b_eq: NDArray[np.float64],
    A_in: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    active_upper: NDArray[np.bool_],
    active_lower: NDArray[np.bool_],
    tol: float = FEAS_TOL,
) -> NDArray[np.float64] | None:
    """Exact solution of min 1/2 U'HU + f'U s.t. A_eq U = b_eq, lower <= A_in U <= upper for a guessed
    active set (rows of A_in at upper / at lower), or None when the guess fails the KKT certificate
    (primal feasibility within ``tol`` and multipliers of the right sign)."""
    idx_upper = np.flatnonzero(active_upper)
    idx_lower = np.flatnonzero(active_lower)
    A_act = np.vstack([A_eq, A_in[idx_upper], A_in[idx_lower]])
    b_act = np.concatenate([b_eq, upper[idx_upper], lower[idx_lower]])
    U: NDArray[np.floating[Any]]
    mu: NDArray[np.floating[Any]]
    if A_act.shape[0] == 0:
        U = -H_inv @ f
        mu = np.zeros(0)
    else:
        # H U + f = A_act' mu  ->  U = H_inv (A_act' mu - f),  A_act U = b_act
        AH = A_act @ H_inv
        S = AH @ A_act.T
        try:
            mu = np.linalg.solve(S, b_act + AH @ f)
        except np.linalg.LinAlgError:
            return None
        U = H_inv @ (A_act.T @ mu - f)
    n_eq, n_upper = A_eq.shape[0], idx_upper.size
    mu_upper, mu_lower = mu[n_eq : n_eq + n_upper], mu[n_eq + n_upper :]
    scale = 1.0 + (np.abs(mu).max() if mu.size else 0.0)
    if np.any(mu_upper > 1e-9 * scale) or np.any(mu_lower < -1e-9 * scale):
        return None
    rows = A_in @ U
    if np.any(rows > upper + tol) or np.any(rows < lower - tol):
        return None
    if A_eq.shape[0] and np.any(np.abs(A_eq @ U - b_eq) > tol * 1e-3):
        return None
    return np.asarray(U, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class OSQPSolution:
    """One OSQP solve: primal ``x`` and dual ``y`` iterates, OSQP's ``status`` value and ``iterations``."""

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    status: int
    iterations: int

    @property
    def solved(self) -> bool:
        """Solved or solved inaccurate (otherwise the caller decides exactly, with DAQP)."""
        return self.status in OSQP_SOLVED


class OSQPProblem:
    """OSQP on a condensed QP of fixed structure: minimise 1/2 U'PU + q'U s.t. lower <= A U <= upper.

    Set up (and its KKT matrix factorised) on construction; a solve changes only ``q``, ``lower`` and
    ``upper``, and never the type OSQP gives a row. With its per-row step size (``rho_is_vec``) OSQP
    classifies the rows from the scaled bounds, loose (both infinite), equality (u - l < 1e-4) or
    inequality, and refactorises the KKT matrix whenever an update of the bounds changes a class; so
    the callers keep, per object, the same rows with lower == upper, the same infinite bounds and the
    same gaps upper - lower (the EOMPC planner: one object per horizon N, its terminal rows always
    equalities). Adaptive rho is off (``adaptive_rho=False``): each of its rho updates would be a
    numerical refactorisation too.
    """

    def __init__(
        self,
        P: NDArray[np.float64],
        A: NDArray[np.float64],
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        *,
        warm_start: bool,
        rho: float = OSQP_RHO,
    ) -> None:
        self.P = sp.triu(sp.csc_matrix(P), format="csc")
        self.A = sp.csc_matrix(A)
        self.A_dense = np.ascontiguousarray(A)
        self.q = np.zeros(P.shape[0])
        self.lower0, self.upper0 = np.array(lower, dtype=float), np.array(upper, dtype=float)
        self.lower, self.upper = self.lower0.copy(), self.upper0.copy()
        self.settings: dict[str, Any] = dict(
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
        self._solver = self.setup()

    def setup(self) -> osqp.OSQP:
        """Set up and factorise OSQP on P, A and the current q and bounds."""
        solver = osqp.OSQP()
        solver.setup(self.P, self.q, self.A, *self._clipped_bounds(), **self.settings)
        return solver

    def _clipped_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return np.maximum(self.lower, -OSQP_INFTY), np.minimum(self.upper, OSQP_INFTY)

    def solve(self) -> OSQPSolution:
        """Solve with the current q and bounds (an update of vectors only: no refactorisation)."""
        lower, upper = self._clipped_bounds()
        self._solver.update(q=self.q, l=lower, u=upper)
        return self._solve()

    def _solve(self) -> OSQPSolution:
        res = self._solver.solve(raise_error=False)
        status = int(res.info.status_val)
        if status not in OSQP_SOLVED and self.settings["warm_starting"]:
            # an infeasible / unfinished iterate is a poor start for the next solve of this N
            self._solver.warm_start(x=np.zeros(self.q.size), y=np.zeros(self.lower.size))
        return OSQPSolution(res.x, res.y, status, int(res.info.iter))

    def active_sets(
        self, U: NDArray[np.float64], y: NDArray[np.float64], rows: NDArray[np.intp]
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """OSQP's guess of the rows at their upper / lower bound (the rule of OSQP's own polish)."""
        AU = self.A_dense[rows] @ U
        y_rows = y[rows]
        return (self.upper[rows] - AU) < y_rows, (AU - self.lower[rows]) < -y_rows


@dataclass(eq=False)
class QPSolvers:
    """The QP objects a planner prepared, by horizon N: exact (DAQP) and OSQP ones. Not frozen: they
    keep factorisations and warm starts between samples."""

    exact: dict[int, DenseQP] = field(default_factory=dict)
    osqp: dict[int, OSQPProblem] = field(default_factory=dict)
