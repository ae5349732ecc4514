"""Set-point moves and the reference (y_ref, K*) they give at a sample time."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import SettingsError

__all__ = ["Move", "Reference", "reference_at", "active_move", "TIME_TOLERANCE"]

TIME_TOLERANCE = 1e-9
"""A move requested at t_r is active from sample times t >= t_r - TIME_TOLERANCE (floating-point
sample times such as 0.1 * 4 must not miss a move requested at 0.4)."""


@dataclass(frozen=True)
class Move:
    """A point-to-point move: at ``request_time`` (s) go to ``target`` (output units) in ``motion_time`` (s)."""

    request_time: float
    target: float | NDArray[np.float64]
    motion_time: float

    def __post_init__(self) -> None:
        if not np.isfinite(self.request_time):
            raise SettingsError(f"Move.request_time: expected a finite time in s but found {self.request_time!r}")
        if not np.isfinite(self.motion_time) or self.motion_time < 0.0:
            raise SettingsError(f"Move.motion_time: expected a time >= 0 s but found {self.motion_time!r}")
        target = np.array(self.target, dtype=float)
        if target.size == 0 or not np.all(np.isfinite(target)):
            raise SettingsError(f"Move.target: expected finite output values but found {self.target!r}")


@dataclass(frozen=True, eq=False)
class Reference:
    """What the controller is asked at one sample: output set point ``y_ref`` (p,) and the remaining
    requested motion time ``k_star`` (K*, samples)."""

    y_ref: NDArray[np.float64]
    k_star: int


def reference_at(moves: Sequence[Move], t: float, dt: float, y_initial: ArrayLike) -> Reference:
    """The reference at time ``t``: the last move with request_time <= t (+ TIME_TOLERANCE) is active.

    K* = max(0, round((request_time + motion_time - t) / dt)), e.g. 60 at t = 0.4 s and 0 at
    t = 1.0 s for the paper's move. With no active move the reference is (y_initial, 0).
    """
    active = active_move(moves, t)
    if active is None:
        return Reference(np.atleast_1d(np.array(y_initial, dtype=float)), 0)
    k_star = max(0, int(round((active.request_time + active.motion_time - t) / dt)))
    return Reference(np.atleast_1d(np.array(active.target, dtype=float)), k_star)


def active_move(moves: Sequence[Move], t: float) -> Move | None:
    """The move active at time ``t``: the last with request_time <= t (+ TIME_TOLERANCE), or None."""
    active = None
    for move in moves:
        if move.request_time <= t + TIME_TOLERANCE and (active is None or move.request_time >= active.request_time):
            active = move
    return active
