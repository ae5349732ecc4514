"""Condensed prediction maps shared by the planners.

Every planner works on one sample vector ``v = [x~ (na) | u_prev (m) | y (p) | y_ref (p)]`` that
the controller fills each sample (the estimator reads the first three blocks, the planners the
first and the last). A plan is a linear function of ``v`` and of the free inputs ``U = [u_0; ...;
u_(N-1)]``; this module builds those maps once, so that a sample only multiplies prepared matrices.

Glossary: x~ = [x; d] the augmented state (n + nd = na), m inputs, p outputs, nv the length of v,
N the horizon (u_k free for k < N, u_k = u_ref after), E and F the selections of the bounds
(lo_u <= E u_k <= hi_u, lo_y <= F x_k <= hi_y; F = None: the bounds are on y_k), S_q = sum_(i<q) A^i B.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .model import AugmentedModel
from .target import TargetCalculator

__all__ = ["Layout", "Bounds", "HorizonMaps", "Predictor", "horizon_maps"]


@dataclass(frozen=True, eq=False)
class Layout:
    """Column layout of ``v`` and the selectors and target maps on it."""

    n: int
    nd: int
    m: int
    p: int

    @property
    def na(self) -> int:
        """Augmented states n + nd."""
        return self.n + self.nd

    @property
    def nv(self) -> int:
        """Length of the sample vector."""
        return self.na + self.m + 2 * self.p

    @property
    def sl_x(self) -> slice:
        """The block x~ of v."""
        return slice(0, self.na)

    @property
    def sl_u(self) -> slice:
        """The block u_prev of v."""
        return slice(self.na, self.na + self.m)

    @property
    def sl_y(self) -> slice:
        """The block y (measurement) of v."""
        return slice(self.na + self.m, self.na + self.m + self.p)

    @property
    def sl_r(self) -> slice:
        """The block y_ref of v."""
        return slice(self.na + self.m + self.p, self.nv)

    def selector(self, start: int, size: int) -> NDArray[np.float64]:
        """The (size, nv) matrix picking entries start..start+size-1 of v."""
        S = np.zeros((size, self.nv))
        S[:, start : start + size] = np.eye(size)
        return S

    @property
    def xsel(self) -> NDArray[np.float64]:
        """Picks x (the plant states) from v."""
        return self.selector(0, self.n)

    @property
    def dsel(self) -> NDArray[np.float64]:
        """Picks d (the disturbance states) from v."""
        return self.selector(self.n, self.nd)

    @property
    def rsel(self) -> NDArray[np.float64]:
        """Picks y_ref from v."""
        return self.selector(self.na + self.m + self.p, self.p)


@dataclass(frozen=True, eq=False)
class Bounds:
    """Bounds resolved against the model: lo_u <= E u_k <= hi_u, lo_y <= F x_k (or y_k) <= hi_y."""

    E: NDArray[np.float64]
    lo_u: NDArray[np.float64]
    hi_u: NDArray[np.float64]
    F: NDArray[np.float64] | None
    lo_y: NDArray[np.float64]
    hi_y: NDArray[np.float64]
    e_is_identity: bool

    @property
    def qu(self) -> int:
        """Rows of E (input bounds per sample)."""
        return int(self.E.shape[0])

    @property
    def qy(self) -> int:
        """Rows of F, or p (output bounds per sample)."""
        return int(self.lo_y.size)


@dataclass(frozen=True, eq=False)
class HorizonMaps:
    """Maps of one horizon N over xi = [v; U] (nv + N m columns): each field is a matrix whose product
    with xi gives the quantity named (``x_ref`` and ``u_ref`` act on v alone)."""

    N: int
    """The horizon, in samples."""
    plan: NDArray[np.float64]
    """Rows u_0..u_(Nmax-1) (Nmax m), then y_0..y_Nmax ((Nmax+1) p); u_k = u_ref for k >= N."""
    bounded: NDArray[np.float64]
    """Rows E u_k for k = 0..Nmax-1, then F x_k (or y_k) for k = 1..Nmax."""
    lower: NDArray[np.float64]
    """Lower bounds of the ``bounded`` rows."""
    upper: NDArray[np.float64]
    """Upper bounds of the ``bounded`` rows."""
    x_N: NDArray[np.float64]
    """The state x_N at the end of the horizon."""
    x_all: NDArray[np.float64]
    """The states x_0..x_Nmax, shape (Nmax + 1, n, columns)."""
    x_ref: NDArray[np.float64]
    """The state target of Eq. (5), on v."""
    u_ref: NDArray[np.float64]
    """The input target of Eq. (5), on v."""
    free_rows: NDArray[np.intp]
    """Index of the bounded rows that depend on U (inputs k < N, outputs k = 1..N-1)."""


class Predictor:
    """The model's responses over N_max steps, simulated once, from which :meth:`maps` cuts the
    :class:`HorizonMaps` of any horizon N by indexing (EOMPC prepares every N in [N_min, N_max]).

    With ``x_0`` from v and a constant disturbance, x_k is the sum of three responses: the free one
    with the disturbance (common to all N), the input pulses u_j, j < N, each A^(k-1-j) B (block
    Toeplitz), and the tail u_k = u_ref for k >= N, S_(k-N) u_ref with S_q = sum_(i<q) A^i B.
    """

    def __init__(
        self, aug: AugmentedModel, target: TargetCalculator | None, layout: Layout, bounds: Bounds, n_max: int
    ) -> None:
        plant = aug.plant
        n, m, nv = plant.n, plant.m, layout.nv
        self.aug, self.layout, self.bounds, self.n_max = aug, layout, bounds, n_max
        if target is None:
            self.x_ref = np.zeros((n, nv))
            self.u_ref = np.zeros((m, nv))
        else:
            self.x_ref = target.Tx_d @ layout.dsel + target.Tx_y @ layout.rsel
            self.u_ref = target.Tu_d @ layout.dsel + target.Tu_y @ layout.rsel
        A, B = plant.A, plant.B
        Bd_d = aug.Bd @ layout.dsel
        free = np.empty((n_max + 1, n, nv))  # x_k on v with u = 0
        tail = np.empty((n_max + 1, n, nv))  # S_q u_ref on v
        pulse = np.empty((n_max + 1, n, m))  # A^(q-1) B, pulse[0] = 0
        free[0], tail[0], pulse[0] = layout.xsel, 0.0, 0.0
        tail_u = B @ self.u_ref
        for k in range(n_max):
            free[k + 1] = A @ free[k] + Bd_d
            tail[k + 1] = A @ tail[k] + tail_u
            pulse[k + 1] = B if k == 0 else A @ pulse[k]
        self._free, self._tail, self._pulse = free, tail, pulse
        self._Cd_d = aug.Cd @ layout.dsel
        self._steps = np.arange(n_max + 1)
        self._lower = np.concatenate([np.tile(bounds.lo_u, n_max), np.tile(bounds.lo_y, n_max)])
        self._upper = np.concatenate([np.tile(bounds.hi_u, n_max), np.tile(bounds.hi_y, n_max)])
        for arr in (self._lower, self._upper):  # shared by the maps of every N
            arr.setflags(write=False)

    def maps(self, N: int, terminal: bool = True) -> HorizonMaps:
        """The maps of horizon N; ``terminal``: EOMPC (the outputs from k = N on equal y_ref and are not
        free rows); ``False`` for the MPC, whose outputs 1..N_max all depend on U."""
        plant, layout, bounds, n_max = self.aug.plant, self.layout, self.bounds, self.n_max
        n, m, nv = plant.n, plant.m, layout.nv
        k = self._steps
        ncol = nv + N * m
        X = np.empty((n_max + 1, n, ncol))
        X[:, :, :nv] = self._free + self._tail[np.maximum(k - N, 0)]
        lag = k[:, None] - np.arange(N)[None, :]  # k - j: x_k gets A^(k-1-j) B u_j for k > j
        X[:, :, nv:] = self._pulse[np.maximum(lag, 0)].transpose(0, 2, 1, 3).reshape(n_max + 1, n, N * m)
        Y = plant.C @ X
        Y[:, :, :nv] += self._Cd_d
        U = np.zeros((n_max, m, ncol))
        U[N:, :, :nv] = self.u_ref
        free_steps = np.arange(min(N, n_max))
        for i in range(m):  # u_j = U_j for j < N
            U[free_steps, i, nv + free_steps * m + i] = 1.0
        plan = np.concatenate([U.reshape(n_max * m, ncol), Y.reshape((n_max + 1) * plant.p, ncol)])
        bounded_u = bounds.E @ U
        bounded_y = Y[1:] if bounds.F is None else bounds.F @ X[1:]
        bounded = np.concatenate([bounded_u.reshape(-1, ncol), bounded_y.reshape(-1, ncol)])
        qu, qy = bounds.qu, bounds.qy
        last_free_output = min(N - 1, n_max) if terminal else n_max
        # rows of E u_j, j < N, then of the outputs k = 1..last_free_output: two contiguous ranges
        free_rows = np.concatenate([np.arange(min(N, n_max) * qu), n_max * qu + np.arange(last_free_output * qy)])
        return HorizonMaps(
            N=N,
            plan=plan,
            bounded=bounded,
            lower=self._lower,
            upper=self._upper,
            x_N=X[min(N, n_max)],
            x_all=X,
            x_ref=self.x_ref,
            u_ref=self.u_ref,
            free_rows=free_rows,
        )


def horizon_maps(
    aug: AugmentedModel,
    target: TargetCalculator | None,
    layout: Layout,
    bounds: Bounds,
    N: int,
    n_max: int,
    terminal: bool = True,
) -> HorizonMaps:
    """:class:`HorizonMaps` for one horizon ``N`` (see :class:`Predictor`, which serves many)."""
    return Predictor(aug, target, layout, bounds, n_max).maps(N, terminal)
