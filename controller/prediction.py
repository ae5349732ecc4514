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

__all__ = ["Layout", "Bounds", "HorizonMaps", "horizon_maps"]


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
        S[:, start:start + size] = np.eye(size)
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


def horizon_maps(
    aug: AugmentedModel,
    target: TargetCalculator | None,
    layout: Layout,
    bounds: Bounds,
    N: int,
    n_max: int,
    terminal: bool = True,
) -> HorizonMaps:
    """Build :class:`HorizonMaps` for horizon ``N`` by simulating the model on linear maps.

    ``terminal``: EOMPC (the outputs from k = N on equal y_ref and are not free rows); ``False``
    for the MPC, whose outputs 1..N_max all depend on U.
    """
    plant = aug.plant
    n, m, p, nv = plant.n, plant.m, plant.p, layout.nv
    ncol = nv + N * m
    xsel = np.hstack([layout.xsel, np.zeros((n, N * m))])
    dsel = np.hstack([layout.dsel, np.zeros((layout.nd, N * m))])
    rsel = layout.rsel
    if target is None:
        x_ref_v = np.zeros((n, nv))
        u_ref_v = np.zeros((m, nv))
    else:
        x_ref_v = target.Tx_d @ layout.dsel + target.Tx_y @ rsel
        u_ref_v = target.Tu_d @ layout.dsel + target.Tu_y @ rsel
    u_tail = np.hstack([u_ref_v, np.zeros((m, N * m))])
    u_maps = []
    for k in range(n_max):
        if k < N:
            Uk = np.zeros((m, ncol))
            Uk[:, nv + k * m: nv + (k + 1) * m] = np.eye(m)
        else:
            Uk = u_tail
        u_maps.append(Uk)
    Bd_d = aug.Bd @ dsel
    Cd_d = aug.Cd @ dsel
    x = xsel
    x_maps, y_maps = [x], [plant.C @ x + Cd_d]
    for k in range(n_max):
        x = plant.A @ x + plant.B @ u_maps[k] + Bd_d
        x_maps.append(x)
        y_maps.append(plant.C @ x + Cd_d)
    plan = np.vstack(u_maps + y_maps)
    E = bounds.E
    con_u = [E @ Uk for Uk in u_maps]
    if bounds.F is None:
        con_y = [y_maps[k] for k in range(1, n_max + 1)]
    else:
        con_y = [bounds.F @ x_maps[k] for k in range(1, n_max + 1)]
    con = np.vstack(con_u + con_y)
    lo = np.concatenate([np.tile(bounds.lo_u, n_max), np.tile(bounds.lo_y, n_max)])
    hi = np.concatenate([np.tile(bounds.hi_u, n_max), np.tile(bounds.hi_y, n_max)])
    qu, qy = bounds.qu, bounds.qy
    free = [np.arange(k * qu, (k + 1) * qu) for k in range(min(N, n_max))]
    last_free_output = min(N - 1, n_max) if terminal else n_max
    free += [n_max * qu + np.arange((k - 1) * qy, k * qy) for k in range(1, last_free_output + 1)]
    free_rows = np.concatenate(free) if free else np.zeros(0, dtype=int)
    return HorizonMaps(
        N=N, plan=plan, con=con, lo=lo, hi=hi, xN=x_maps[min(N, n_max)], x_all=np.stack(x_maps), x_ref=x_ref_v, u_ref=u_ref_v,
        free_rows=free_rows,
    )
