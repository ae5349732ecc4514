"""The one seam through which tests and benchmarks reach inside a built controller.

The package never imports this module. It hands out the QP objects a controller's planner prepared,
by horizon N (mutable: a benchmark swaps in baselines, e.g. solvers set up again at every solve).
"""

from __future__ import annotations

from .base import Controller
from .eompc import EnergyOptimalPlanner
from .mpc import OffsetFreeMPCPlanner
from .qp import QPSolvers

__all__ = ["qp_solvers"]


def qp_solvers(controller: Controller) -> QPSolvers:
    """The exact (DAQP) and OSQP problems of the controller's planner, by horizon N."""
    planner = controller.planner
    if not isinstance(planner, EnergyOptimalPlanner | OffsetFreeMPCPlanner):
        raise TypeError(f"planner: expected one of this package's planners but found {type(planner).__name__}")
    return planner._solvers
