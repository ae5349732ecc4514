"""QP solver backends behind one small interface.

``DenseQP``: the exact dense active-set solver DAQP on a condensed QP
    minimize 1/2 U' H U + f' U  s.t.  bl <= [U; A U] <= bu  (rows with ``sense`` 5 are equalities),
set up once (its factorisation is kept) and then only ``f`` and the bounds change per solve.

``SparseOSQP``: OSQP on the sparse (state and input) formulation, set up once with the
structure of every horizon N at the same time; a sample changes only ``q``, ``l`` and ``u``.
OSQP's answer is made exact by :func:`kkt_refine`: the active set OSQP identifies is solved exactly
and accepted only with a primal and dual (KKT) certificate; otherwise the caller asks DAQP.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np
import osqp
import scipy.sparse as sp

__all__ = ["DenseQP", "QPResult", "SparseOSQP", "kkt_refine", "FEAS_TOL", "DAQP_PRIMAL_TOL"]

FEAS_TOL = 1e-9
"""Absolute tolerance (constraint units: A, m) of every feasibility certificate in this package."""

DAQP_PRIMAL_TOL = 1e-10
"""DAQP primal tolerance (its default 1e-6 would accept micrometre violations of position bounds)."""

EXIT_OPTIMAL = (1, 2)  # DAQP: 1 optimal, 2 soft optimal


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
            x, _, flag, info = daqp.solve(self.H, f, self.A, bu, bl, self.sense, primal_tol=DAQP_PRIMAL_TOL)
        else:
            if self._model is None:
                model = daqp.Model()
                model.setup(self.H, f, self.A, bu, bl, self.sense)
                settings = model.settings
                settings["primal_tol"] = DAQP_PRIMAL_TOL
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
    mu_hi, mu_lo = mu[n_eq:n_eq + n_hi], mu[n_eq + n_hi:]
    scale = 1.0 + (np.abs(mu).max() if mu.size else 0.0)
    if np.any(mu_hi > 1e-9 * scale) or np.any(mu_lo < -1e-9 * scale):
        return None
    c = A_in @ U
    if np.any(c > hi + tol) or np.any(c < lo - tol):
        return None
    if A_eq.shape[0] and np.any(np.abs(A_eq @ U - b_eq) > tol * 1e-3):
        return None
    return U


class SparseOSQP:
    """OSQP on the sparse formulation over z = [x_0..x_Nmax (n each), u_0..u_(Nmax-1) (m each)].

    Constraint rows (fixed for the controller's life):
      dyn:  x_0 = x^ ; x_(k+1) - A x_k - B u_k = Bd d^        (equalities on vectors)
      uin:  E u_k in [u_min, u_max]; with E = I also u_k = u_ref for k >= N (bounds switched)
      ueq:  (E != I only) u_k in [-inf, inf] or [u_ref, u_ref]
      out:  C x_k (or F x_k) in bounds, k = 1..Nmax (output bounds shifted by Cd d^)
      term: x_k, k = 1..Nmax, in [x_ref, x_ref] for k = N and [-inf, inf] otherwise (EOMPC only)
    A new horizon, estimate or target changes only ``l``/``u`` (and ``q`` for the MPC), so the KKT
    factorisation is never redone for them (``rho_is_vec`` is off: switching a row between
    equality and inequality would otherwise change rho and refactorise).
    """

    def __init__(self, aug, bounds, n_max: int, P_u: np.ndarray, P_x: np.ndarray | None, terminal: bool,
                 warm_start: bool, rebuild: bool) -> None:
        plant = aug.plant
        n, m, p, nd = plant.n, plant.m, plant.p, aug.nd
        self.n, self.m, self.p, self.nd, self.n_max = n, m, p, nd, n_max
        self.aug, self.bounds, self.terminal = aug, bounds, terminal
        nx, nu = (n_max + 1) * n, n_max * m
        self.nx, self.nu = nx, nu
        I_N = sp.eye(n_max, format="csc")
        # dynamics
        Ax = sp.kron(sp.eye(n_max + 1), -sp.eye(n)) + sp.kron(sp.eye(n_max + 1, k=-1), sp.csc_matrix(plant.A))
        Bu = sp.kron(sp.vstack([sp.csc_matrix((1, n_max)), I_N]), sp.csc_matrix(plant.B))
        dyn = sp.hstack([Ax, Bu])
        rows = [dyn]
        sizes = {"dyn": dyn.shape[0]}
        uin = sp.hstack([sp.csc_matrix((n_max * bounds.qu, nx)), sp.kron(I_N, sp.csc_matrix(bounds.E))])
        rows.append(uin)
        sizes["uin"] = uin.shape[0]
        self.merge_ueq = bounds.e_is_identity
        if terminal and not self.merge_ueq:
            ueq = sp.hstack([sp.csc_matrix((nu, nx)), sp.eye(nu)])
            rows.append(ueq)
            sizes["ueq"] = nu
        sel = sp.csc_matrix(plant.C if bounds.F is None else bounds.F)
        out = sp.hstack([sp.kron(sp.hstack([sp.csc_matrix((n_max, 1)), I_N]), sel), sp.csc_matrix((n_max * bounds.qy, nu))])
        rows.append(out)
        sizes["out"] = out.shape[0]
        if terminal:
            term = sp.hstack([sp.csc_matrix((n_max * n, n)), sp.eye(n_max * n), sp.csc_matrix((n_max * n, nu))])
            rows.append(term)
            sizes["term"] = term.shape[0]
        self.A = sp.vstack(rows, format="csc")
        offsets, start = {}, 0
        for key, size in sizes.items():
            offsets[key] = slice(start, start + size)
            start += size
        self.rows = offsets
        self.P = sp.block_diag([sp.csc_matrix(P_x) if P_x is not None else sp.csc_matrix((nx, nx)),
                                sp.csc_matrix(P_u)], format="csc")
        self.P = sp.triu(self.P, format="csc")
        self.q = np.zeros(nx + nu)
        self.l = np.full(self.A.shape[0], -np.inf)
        self.u = np.full(self.A.shape[0], np.inf)
        self.l[offsets["uin"]] = np.tile(bounds.lo_u, n_max)
        self.u[offsets["uin"]] = np.tile(bounds.hi_u, n_max)
        self.l[offsets["out"]] = np.tile(bounds.lo_y, n_max)
        self.u[offsets["out"]] = np.tile(bounds.hi_y, n_max)
        self._l0, self._u0 = self.l.copy(), self.u.copy()
        self.settings = dict(
            verbose=False, polishing=False, eps_abs=1e-7, eps_rel=1e-7, max_iter=20000,
            rho_is_vec=False, adaptive_rho=True, warm_starting=warm_start, check_termination=10,
        )
        self.rebuild = rebuild
        self._solver: osqp.OSQP | None = None

    def set_vectors(self, x_hat: np.ndarray, d_hat: np.ndarray, N: int | None, x_ref: np.ndarray | None,
                    u_ref: np.ndarray | None) -> None:
        """Bounds for the current estimate and, for EOMPC, the horizon N and target (x_ref, u_ref)."""
        n, m, n_max = self.n, self.m, self.n_max
        l, u = self.l, self.u
        l[:] = self._l0
        u[:] = self._u0
        dyn = self.rows["dyn"]
        rhs = np.concatenate([-x_hat, np.tile(-(self.aug.Bd @ d_hat), n_max)])
        l[dyn] = rhs
        u[dyn] = rhs
        if self.nd and self.bounds.F is None:
            shift = np.tile(self.aug.Cd @ d_hat, n_max)
            l[self.rows["out"]] -= shift
            u[self.rows["out"]] -= shift
        if self.terminal:
            key = "uin" if self.merge_ueq else "ueq"
            s = self.rows[key]
            tail = np.tile(u_ref, n_max - N)
            l[s.start + N * m:s.stop] = tail
            u[s.start + N * m:s.stop] = tail
            t = self.rows["term"]
            l[t.start + (N - 1) * n:t.start + N * n] = x_ref
            u[t.start + (N - 1) * n:t.start + N * n] = x_ref

    def solve(self):
        """Solve with the current vectors; returns (primal z, duals y, status_val, iterations)."""
        if self._solver is None or self.rebuild:
            solver = osqp.OSQP()
            solver.setup(self.P, self.q, self.A, self.l, self.u, **self.settings)
            self._solver = solver
        else:
            self._solver.update(q=self.q, l=self.l, u=self.u)
        res = self._solver.solve(raise_error=False)
        return res.x, res.y, int(res.info.status_val), int(res.info.iter), int(res.info.rho_updates)

    def active_sets(self, z: np.ndarray, y: np.ndarray, rows: slice) -> tuple[np.ndarray, np.ndarray]:
        """OSQP's guess of active upper/lower bounds in ``rows`` (the rule of OSQP's own polish)."""
        Az = self.A[rows] @ z
        yr = y[rows]
        return (self.u[rows] - Az) < yr, (Az - self.l[rows]) < -yr
