"""Everything EOMPC prepares for one horizon N of Problem C, built once per N at construction.

Glossary (v and U as in :mod:`controller.prediction`):
  N        the settling horizon: u_k = u_ref for k >= N, and x_N = x_ref
  Gamma_N  how x_N depends on U: the n terminal equality rows Gamma_N U = b_N
  b_N      their right-hand side x_ref - (x_N with U = 0), linear in v
  R, W     the energy weight, and W = blockdiag(R, .., R) over the N inputs: the cost is U' W U
  K_N      the least-norm solution of the equality rows alone, U = K_N b_N = inv(W) Gamma' inv(Gamma inv(W) Gamma') b_N
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .errors import ModelError
from .plan import Candidate, CondensedQP, PlannerSetup, QPBounds, split_input_rows
from .prediction import HorizonMaps, Predictor

__all__ = ["Horizon", "prepare_horizon"]

EQUALITY = 5
"""DAQP's sense of an equality row."""


@dataclass(frozen=True, eq=False)
class Horizon:
    """Problem C at one horizon N, as maps on the sample vector v and on the free inputs U."""

    N: int
    maps: HorizonMaps
    terminal_rows: NDArray[np.float64]
    """Gamma_N (n, N m)."""
    terminal_rhs: NDArray[np.float64]
    """b_N = terminal_rhs @ v (n, nv)."""
    least_norm_gain: NDArray[np.float64]
    """K_N (N m, n)."""
    plan_of_sample: NDArray[np.float64]
    """The plan vector is plan_of_sample @ v + plan_of_inputs @ U."""
    plan_of_inputs: NDArray[np.float64]
    bounded_of_sample: NDArray[np.float64]
    """The bounded rows (E u_k, then y_k or F x_k) are bounded_of_sample @ v + bounded_of_inputs @ U."""
    bounded_of_inputs: NDArray[np.float64]
    candidate: Candidate
    """The least-norm plan U = K_N b_N with its bound check: the optimum whenever it is admissible."""
    hessian: NDArray[np.float64]
    """2 W, the Hessian of the energy cost."""
    hessian_inverse: NDArray[np.float64]
    linear_cost: NDArray[np.float64]
    """f of the QP: zero (the energy cost has no linear term)."""
    exact: CondensedQP
    """The condensed QP for DAQP: simple bounds on U (E = I) or the E rows, then the n terminal
    equalities, then the free output rows."""

    @property
    def free_rows(self) -> NDArray[np.intp]:
        """Index of the bounded rows that depend on U."""
        return self.maps.free_rows


def prepare_horizon(setup: PlannerSetup, predictor: Predictor, R: NDArray[np.float64], N: int) -> Horizon:
    """The :class:`Horizon` of N; a :class:`ModelError` when x_N cannot be brought to every target."""
    n, nv = setup.model.n, setup.layout.nv
    maps = predictor.maps(N)
    Gamma = maps.x_N[:, nv:]
    terminal_rhs = maps.x_ref - maps.x_N[:, :nv]
    W_inv = np.kron(np.eye(N), np.linalg.inv(R))
    W_inv_Gamma_t = W_inv @ Gamma.T
    gram = Gamma @ W_inv_Gamma_t
    if np.linalg.matrix_rank(gram) < n:
        raise ModelError(
            f"(A, B): expected a controllable pair (rest at any target in {N} samples) but "
            f"[A^(N-1) B .. B] has rank {np.linalg.matrix_rank(gram)} < {n}"
        )
    K_N = W_inv_Gamma_t @ np.linalg.inv(gram)
    plan_of_sample, plan_of_inputs = maps.plan[:, :nv], maps.plan[:, nv:]
    bounded_of_sample, bounded_of_inputs = maps.bounded[:, :nv], maps.bounded[:, nv:]
    K_b = K_N @ terminal_rhs
    plan_least_norm = plan_of_sample + plan_of_inputs @ K_b
    bounded_least_norm = bounded_of_sample + bounded_of_inputs @ K_b
    candidate = Candidate(
        map=np.ascontiguousarray(np.vstack([plan_least_norm, bounded_least_norm, -bounded_least_norm])),
        limits=np.concatenate([maps.upper, -maps.lower]),
        plan_size=setup.plan_size,
    )
    general, n_simple, simple_upper, simple_lower = split_input_rows(maps.free_rows, setup.bounds, setup.n_max, N)
    rows = np.vstack([Gamma, bounded_of_inputs[general]])
    sense = np.zeros(n_simple + rows.shape[0], dtype=np.int32)
    sense[n_simple : n_simple + n] = EQUALITY
    shift = np.vstack([np.zeros((n_simple, nv)), terminal_rhs, -bounded_of_sample[general]])
    hessian = np.asarray(2.0 * np.kron(np.eye(N), R), dtype=np.float64)
    exact = CondensedQP(
        hessian=hessian,
        rows=rows,
        sense=sense,
        bounds=QPBounds(
            upper0=np.concatenate([simple_upper, np.zeros(n), maps.upper[general]]),
            lower0=np.concatenate([simple_lower, np.zeros(n), maps.lower[general]]),
            shift=np.ascontiguousarray(shift),
        ),
    )
    return Horizon(
        N=N,
        maps=maps,
        terminal_rows=Gamma,
        terminal_rhs=terminal_rhs,
        least_norm_gain=K_N,
        plan_of_sample=plan_of_sample,
        plan_of_inputs=plan_of_inputs,
        bounded_of_sample=bounded_of_sample,
        bounded_of_inputs=bounded_of_inputs,
        candidate=candidate,
        hessian=hessian,
        hessian_inverse=0.5 * W_inv,
        linear_cost=np.zeros(N * setup.model.plant.m),
        exact=exact,
    )
