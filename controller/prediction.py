"""Condensed prediction maps shared by the planners.

Every planner works on one vector ``v = [x~ (na) | u_prev (m) | y (p) | y_ref (p)]`` that the
controller fills each sample (the estimator reads the first three blocks, the planners the first
and the last). A plan is a linear function of ``v`` and of the free inputs ``U = [u_0; ...;
u_(N-1)]``; this module builds those maps once, so that a sample only multiplies prepared matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import AugmentedModel
from .target import TargetCalculator

__all__ = ["Layout", "Bounds", "HorizonMaps", "Predictor", "horizon_maps", "stepwise_maps"]


@dataclass(frozen=True, eq=False)
class Layout:
    """Column layout of ``v`` and the selectors and target maps on it."""

    n: int
    nd: int
    m: int
    p: int

    @property
    def na(self) -> int:
        return self.n + self.nd

    @property
    def nv(self) -> int:
        return self.na + self.m + 2 * self.p

    @property
    def sl_x(self) -> slice:
        return slice(0, self.na)

    @property
    def sl_u(self) -> slice:
        return slice(self.na, self.na + self.m)

    @property
    def sl_y(self) -> slice:
        return slice(self.na + self.m, self.na + self.m + self.p)

    @property
    def sl_r(self) -> slice:
        return slice(self.na + self.m + self.p, self.nv)

    def selector(self, start: int, size: int) -> np.ndarray:
        S = np.zeros((size, self.nv))
        S[:, start : start + size] = np.eye(size)
        return S

    @property
    def xsel(self) -> np.ndarray:
        return self.selector(0, self.n)

    @property
    def dsel(self) -> np.ndarray:
        return self.selector(self.n, self.nd)

    @property
    def rsel(self) -> np.ndarray:
        return self.selector(self.na + self.m + self.p, self.p)


@dataclass(frozen=True, eq=False)
class Bounds:
    """Bounds resolved against the model: lo_u <= E u_k <= hi_u, lo_y <= F x_k (or y_k) <= hi_y."""

    E: np.ndarray
    lo_u: np.ndarray
    hi_u: np.ndarray
    F: np.ndarray | None
    lo_y: np.ndarray
    hi_y: np.ndarray
    e_is_identity: bool

    @property
    def qu(self) -> int:
        return self.E.shape[0]

    @property
    def qy(self) -> int:
        return self.lo_y.size


@dataclass(frozen=True, eq=False)
class HorizonMaps:
    """Maps of one horizon N over xi = [v; U] (nv + N m columns).

    ``plan`` rows: u_0..u_(Nmax-1) (Nmax m) then y_0..y_Nmax ((Nmax+1) p), u_k = u_ref for k >= N.
    ``con`` rows: E u_k for k = 0..Nmax-1, then F x_k (or y_k) for k = 1..Nmax, with bounds lo, hi.
    ``xN``: the state x_N; ``x_all``: the states x_0..x_Nmax (Nmax + 1, n, columns);
    ``x_ref``, ``u_ref``: the target (Eq. 5) on v.
    """

    N: int
    plan: np.ndarray
    con: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    xN: np.ndarray
    x_all: np.ndarray
    x_ref: np.ndarray
    u_ref: np.ndarray
    #: index of the constraint rows that depend on U (inputs k < N, outputs k = 1..N-1)
    free_rows: np.ndarray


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
        self._lo = np.concatenate([np.tile(bounds.lo_u, n_max), np.tile(bounds.lo_y, n_max)])
        self._hi = np.concatenate([np.tile(bounds.hi_u, n_max), np.tile(bounds.hi_y, n_max)])
        for arr in (self._lo, self._hi):  # shared by the maps of every N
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
        con_u = bounds.E @ U
        con_y = Y[1:] if bounds.F is None else bounds.F @ X[1:]
        con = np.concatenate([con_u.reshape(-1, ncol), con_y.reshape(-1, ncol)])
        qu, qy = bounds.qu, bounds.qy
        last_free_output = min(N - 1, n_max) if terminal else n_max
        # rows of E u_j, j < N, then of the outputs k = 1..last_free_output: two contiguous ranges
        free_rows = np.concatenate([np.arange(min(N, n_max) * qu), n_max * qu + np.arange(last_free_output * qy)])
        return HorizonMaps(
            N=N,
            plan=plan,
            con=con,
            lo=self._lo,
            hi=self._hi,
            xN=X[min(N, n_max)],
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


def stepwise_maps(
    aug: AugmentedModel, target: TargetCalculator, layout: Layout, bounds: Bounds, N: int, n_max: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reference for :class:`Predictor` (tests, benchmarks; F = None): (x_all, plan, con) of horizon N
    by stepping x+ = A x + B u_k + Bd d on linear maps of [v; U], one N at a time."""
    plant = aug.plant
    n, m, nv = plant.n, plant.m, layout.nv
    ncol = nv + N * m
    xsel = np.hstack([layout.xsel, np.zeros((n, N * m))])
    dsel = np.hstack([layout.dsel, np.zeros((layout.nd, N * m))])
    u_ref = target.Tu_d @ layout.dsel + target.Tu_y @ layout.rsel
    u_maps = []
    for k in range(n_max):
        Uk = np.zeros((m, ncol))
        if k < N:
            Uk[:, nv + k * m : nv + (k + 1) * m] = np.eye(m)
        else:
            Uk[:, :nv] = u_ref
        u_maps.append(Uk)
    x, xs = xsel, [xsel]
    for k in range(n_max):
        x = plant.A @ x + plant.B @ u_maps[k] + aug.Bd @ dsel
        xs.append(x)
    ys = [plant.C @ x + aug.Cd @ dsel for x in xs]
    plan = np.vstack(u_maps + ys)
    con = np.vstack([bounds.E @ u for u in u_maps] + ys[1:])
    return np.stack(xs), plan, con
