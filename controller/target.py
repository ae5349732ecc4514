"""Steady-state target calculation, Eq. (5).

[I - A, -B; C, 0] [x_ref; u_ref] = [Bd d; y_ref - Cd d]. The matrix does not depend on d or y_ref,
so it is inverted once and the target is a linear map of (d, y_ref).

Glossary: Tx_d, Tx_y map d and y_ref to x_ref; Tu_d, Tu_y map them to u_ref.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import TargetError
from .model import AugmentedModel

__all__ = ["TargetCalculator"]


class TargetCalculator:
    """Eq. (5) prepared once: ``x_ref = Tx_d d + Tx_y y_ref``, ``u_ref = Tu_d d + Tu_y y_ref``.

    Raises :class:`TargetError` when the system is not square (p != m) or singular (no steady state
    reaches every set point, e.g. an output with no static influence of the inputs).
    """

    def __init__(self, aug: AugmentedModel) -> None:
        plant = aug.plant
        n, m, p = plant.n, plant.m, plant.p
        if p != m:
            raise TargetError(
                f"target matrix [I - A, -B; C, 0]: expected a square system (p = m) but found p = {p}, m = {m}"
            )
        M = np.block([[np.eye(n) - plant.A, -plant.B], [plant.C, np.zeros((p, m))]])
        rank = np.linalg.matrix_rank(M)
        if rank < n + m:
            raise TargetError(
                f"target matrix [I - A, -B; C, 0]: expected a nonsingular matrix (rank {n + m}) but found rank {rank}"
            )
        Minv = np.linalg.inv(M)
        rhs_d = np.vstack([aug.Bd, -aug.Cd])  # (n + p, nd)
        rhs_y = np.vstack([np.zeros((n, p)), np.eye(p)])  # (n + p, p)
        Td, Ty = Minv @ rhs_d, Minv @ rhs_y
        self.n, self.m, self.p, self.nd = n, m, p, aug.nd
        self.Tx_d, self.Tu_d = Td[:n], Td[n:]
        self.Tx_y, self.Tu_y = Ty[:n], Ty[n:]
        for arr in (self.Tx_d, self.Tu_d, self.Tx_y, self.Tu_y):
            arr.setflags(write=False)

    def solve(self, d: ArrayLike, y_ref: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(x_ref, u_ref) for disturbance estimate ``d`` (nd,) and set point ``y_ref`` (p,)."""
        d_vec = np.asarray(d, dtype=float).reshape(self.nd)
        y_vec = np.asarray(y_ref, dtype=float).reshape(self.p)
        return self.Tx_d @ d_vec + self.Tx_y @ y_vec, self.Tu_d @ d_vec + self.Tu_y @ y_vec
