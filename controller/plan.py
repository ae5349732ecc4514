"""What the two planners share: what they are built from, what they return for one sample, and the
pieces of their exact condensed QPs that are the same for both.

Glossary: v, the sample vector [x~ | u_prev | y | y_ref] (see :mod:`controller.prediction`); U, the
free inputs u_0..u_(N-1) stacked; N, the horizon; E, the input selection of the bounds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from .model import AugmentedModel
from .prediction import Bounds, Layout
from .qp import DenseQP
from .target import TargetCalculator

__all__ = [
    "PlannerSetup",
    "Plan",
    "Planner",
    "SolverEffort",
    "Candidate",
    "QPBounds",
    "CondensedQP",
    "split_input_rows",
]


@dataclass(frozen=True, eq=False)
class PlannerSetup:
    """What a planner is built from besides its weights: the augmented model, the target (Eq. 5),
    the layout of the sample vector, the bounds, the horizon N_max and the QP backend."""

    model: AugmentedModel
    target: TargetCalculator
    layout: Layout
    bounds: Bounds
    n_max: int
    backend: str
    warm_start: bool = True
    """OSQP: start each solve from the previous solution of the same problem."""

    @property
    def plan_size(self) -> int:
        """Length of a plan vector: u_0..u_(Nmax-1) then y_0..y_Nmax."""
        plant = self.model.plant
        return self.n_max * plant.m + (self.n_max + 1) * plant.p


class Plan(NamedTuple):
    """What a planner decided at one sample. Immutable, and a named tuple rather than a frozen
    dataclass because one is made every sample: a frozen dataclass's __init__ (one
    object.__setattr__ per field) cost 0.65 us of a 10 us step."""

    vector: NDArray[np.float64]
    """[u_0; ..; u_(Nmax-1); y_0; ..; y_Nmax] stacked (:attr:`PlannerSetup.plan_size`)."""
    horizon: int
    """The horizon N chosen (N_max for the MPC)."""
    status: str
    """``"optimal"``, ``"time-optimal"`` or ``"fallback: ..."`` (see the planner modules)."""
    qps: int
    """QP instances solved (a closed-form candidate checked counts as one)."""
    iterations: int
    """Iterations of the QP solvers."""


class Planner(Protocol):
    """The interface the controller uses: one plan per sample, and a reset between runs."""

    def plan(self, sample: NDArray[np.float64], k_star: int) -> Plan: ...

    def reset(self) -> None: ...


@dataclass(slots=True)
class SolverEffort:
    """QPs solved and solver iterations, tallied while one sample is planned (then put in its Plan)."""

    qps: int = 0
    iterations: int = 0

    def add(self, iterations: int = 0) -> None:
        """One more QP (or closed-form candidate), with its solver iterations."""
        self.qps += 1
        self.iterations += iterations


@dataclass(frozen=True, eq=False)
class Candidate:
    """A plan linear in the sample vector, checked against every bound with one matrix-vector product:
    ``map @ v`` = [plan; bounded rows; -bounded rows], admissible when the last two blocks are at most
    ``limits`` = [upper; -lower]."""

    map: NDArray[np.float64]
    limits: NDArray[np.float64]
    plan_size: int

    def evaluate(self, sample: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The plan vector for this sample when it satisfies every bound, else None."""
        values = self.map @ sample
        if (values[self.plan_size :] <= self.limits).all():
            return values[: self.plan_size]
        return None


@dataclass(frozen=True, eq=False)
class QPBounds:
    """Bounds of a condensed QP's rows that move with the sample: upper0 + shift v, lower0 + shift v."""

    upper0: NDArray[np.float64]
    lower0: NDArray[np.float64]
    shift: NDArray[np.float64]

    def at(self, sample: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(upper, lower) for the sample vector."""
        moved = self.shift @ sample
        return self.upper0 + moved, self.lower0 + moved


@dataclass(frozen=True, eq=False)
class CondensedQP:
    """The data of an exact condensed QP for DAQP: Hessian, constraint rows (after the simple bounds),
    their sense (5 = equality) and bounds."""

    hessian: NDArray[np.float64]
    rows: NDArray[np.float64]
    sense: NDArray[np.int32]
    bounds: QPBounds

    def solver(self) -> DenseQP:
        """A DAQP solver of this QP (set up by its first solve)."""
        return DenseQP(self.hessian, self.rows, self.sense)


def split_input_rows(
    rows: NDArray[np.intp], bounds: Bounds, n_max: int, N: int
) -> tuple[NDArray[np.intp], int, NDArray[np.float64], NDArray[np.float64]]:
    """With E = I the input rows among ``rows`` (bound rows: E u_k for k < N_max first) are simple
    bounds on the N m entries of U, the kind DAQP handles cheaply: (the other rows, the number of
    simple bounds, their upper and their lower values). Otherwise every row stays general."""
    if not bounds.e_is_identity:
        return rows, 0, np.zeros(0), np.zeros(0)
    n_input_rows = np.count_nonzero(rows < n_max * bounds.qu)
    return rows[n_input_rows:], N * bounds.qu, np.tile(bounds.hi_u, N), np.tile(bounds.lo_u, N)
