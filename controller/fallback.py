"""The EOMPC fallback when Problem D has no solution: the least-violation plan at N = N_max.

It minimises the terminal output error sum_{k=Nmax}^{Nmax+n-1} |y_k - y_ref|^2 (plus 1e-6 times
the energy, scaled) subject to all bounds; when even the bounds cannot be met, it is the least-norm
plan at N_max with its inputs clipped to the bounds (status :data:`STATUS_FALLBACK_CLIPPED`).

Glossary: O the observability matrix [C; C A; ..; C A^(n-1)], so that O (x_N - x_ref) stacks the
terminal output errors; Gamma_N and b_N the terminal equalities of :mod:`controller.horizon`
(x_N - x_ref = Gamma_N U - b_N); W = blockdiag(R) the energy weight over the N_max inputs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .horizon import Horizon
from .plan import Plan, PlannerSetup, SolverEffort, split_input_rows
from .qp import DenseQP

__all__ = ["LeastViolation", "STATUS_FALLBACK_CLIPPED", "FALLBACK_ENERGY_WEIGHT"]

STATUS_FALLBACK_CLIPPED = "fallback: bounds cannot be met, clipped least-norm plan at N_max"

FALLBACK_ENERGY_WEIGHT = 1e-6
"""Weight of the energy against the terminal error (relative to their scales): just enough to make
the QP strictly convex."""


class LeastViolation:
    """The least-violation QP at N = N_max, prepared once (DAQP set up by its first solve)."""

    def __init__(
        self, setup: PlannerSetup, horizon: Horizon, observability: NDArray[np.float64], R: NDArray[np.float64]
    ) -> None:
        n_max = setup.n_max
        self.setup, self.horizon, self.observability = setup, horizon, observability
        # the terminal output errors as a function of U: O Gamma_N U - O b_N
        self.observed_gamma = observability @ horizon.terminal_rows
        OG = self.observed_gamma
        W = np.kron(np.eye(n_max), R)
        scale = max(np.trace(OG.T @ OG) / W.shape[0], 1e-300)
        H = 2.0 * (OG.T @ OG + FALLBACK_ENERGY_WEIGHT * scale * W)
        rows = np.arange(horizon.bounded_of_inputs.shape[0])
        self.general, n_simple, self.simple_upper, self.simple_lower = split_input_rows(
            rows, setup.bounds, n_max, n_max
        )
        self.qp = DenseQP(H, horizon.bounded_of_inputs[self.general], np.zeros(n_simple + self.general.size, np.int32))

    def plan(self, sample: NDArray[np.float64], status: str, effort: SolverEffort) -> Plan:
        """The least-violation plan (with ``status``), or the clipped least-norm plan."""
        h, general, bounds, n_max = self.horizon, self.general, self.setup.bounds, self.setup.n_max
        f = -2.0 * self.observed_gamma.T @ (self.observability @ (h.terminal_rhs @ sample))
        shift = h.bounded_of_sample[general] @ sample
        upper = np.concatenate([self.simple_upper, h.maps.upper[general] - shift])
        lower = np.concatenate([self.simple_lower, h.maps.lower[general] - shift])
        res = self.qp.solve(f, upper, lower)
        effort.add(res.iterations)
        if res.x is not None:
            return Plan(
                h.plan_of_sample @ sample + h.plan_of_inputs @ res.x, n_max, status, effort.qps, effort.iterations
            )
        U = h.least_norm_gain @ (h.terminal_rhs @ sample)
        if bounds.e_is_identity:
            U = np.clip(U, np.tile(bounds.lo_u, n_max), np.tile(bounds.hi_u, n_max))
        plan = h.plan_of_sample @ sample + h.plan_of_inputs @ U
        return Plan(plan, n_max, STATUS_FALLBACK_CLIPPED, effort.qps, effort.iterations)
