"""The EOMPC fallback when Problem D has no solution: the least-violation plan at N = N_max.

It minimises the terminal output error sum_{k=Nmax}^{Nmax+n-1} |y_k - y_ref|^2 (plus 1e-6 times
the energy, scaled) subject to all bounds. When even the bounds cannot be met (the axis moves too
fast to stop inside its position band), it is the least-overshoot plan: the inputs inside their
bounds, the largest violation of the output (or state) bounds over the horizon as small as it can
be, i.e. braking as hard as the input bounds allow (status :data:`STATUS_FALLBACK_OVERSHOOT`).
Only if that QP fails too (input bounds that contradict each other through E) is the least-norm
plan clipped to the bounds (:data:`STATUS_FALLBACK_CLIPPED`).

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

__all__ = ["LeastViolation", "STATUS_FALLBACK_OVERSHOOT", "STATUS_FALLBACK_CLIPPED", "FALLBACK_ENERGY_WEIGHT"]

STATUS_FALLBACK_OVERSHOOT = "fallback: bounds cannot be met, least-overshoot plan at N_max"
STATUS_FALLBACK_CLIPPED = "fallback: bounds cannot be met, clipped least-norm plan at N_max"

OVERSHOOT_UNIT_M = 1e-4
"""The slack variable of the least-overshoot QP counts in this unit (0.1 mm): its weight (1) then
dwarfs the 1e-6-weighted, scaled least-violation cost that only breaks ties (the inputs after the
peak), and DAQP's tolerances still resolve it (at 1 um units it reported infeasible problems)."""

_NO_BOUND = 1e30  # DAQP reads bounds beyond 1e30 as absent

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
        self.overshoot = _least_overshoot_qp(H / scale, horizon.bounded_of_inputs[self.general], self.general, setup)
        self._scale = scale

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
        overshoot = self._least_overshoot(f, shift, effort)
        if overshoot is not None:
            plan = h.plan_of_sample @ sample + h.plan_of_inputs @ overshoot
            return Plan(plan, n_max, STATUS_FALLBACK_OVERSHOOT, effort.qps, effort.iterations)
        U = h.least_norm_gain @ (h.terminal_rhs @ sample)
        if bounds.e_is_identity:
            U = np.clip(U, np.tile(bounds.lo_u, n_max), np.tile(bounds.hi_u, n_max))
        plan = h.plan_of_sample @ sample + h.plan_of_inputs @ U
        return Plan(plan, n_max, STATUS_FALLBACK_CLIPPED, effort.qps, effort.iterations)

    def _least_overshoot(
        self, f: NDArray[np.float64], shift: NDArray[np.float64], effort: SolverEffort
    ) -> NDArray[np.float64] | None:
        """U of the least-overshoot QP (``f`` and ``shift`` as in :meth:`plan`), or None if it fails."""
        h, general = self.horizon, self.general
        is_output = general >= self.setup.n_max * self.setup.bounds.qu
        upper = h.maps.upper[general] - shift
        lower = h.maps.lower[general] - shift
        # output rows twice: y - s <= upper, and y + s >= lower; input rows as they are; then s >= 0
        general_upper = np.concatenate(
            [np.where(is_output, upper, upper), np.full(np.count_nonzero(is_output), _NO_BOUND)]
        )
        general_lower = np.concatenate([np.where(is_output, -_NO_BOUND, lower), lower[is_output]])
        res = self.overshoot.solve(
            np.append(f / self._scale * FALLBACK_ENERGY_WEIGHT, 0.0),
            np.concatenate([self.simple_upper, general_upper, [_NO_BOUND]]),
            np.concatenate([self.simple_lower, general_lower, [0.0]]),
        )
        effort.add(res.iterations)
        return None if res.x is None else res.x[:-1]


def _least_overshoot_qp(
    H_violation: NDArray[np.float64], rows: NDArray[np.float64], general: NDArray[np.intp], setup: PlannerSetup
) -> DenseQP:
    """min s^2 + 1e-6 (least-violation cost) over [U; s], with s >= 0 widening the output bounds
    (in units of OVERSHOOT_UNIT_M); the constraint rows are as :meth:`LeastViolation._least_overshoot`
    orders their bounds."""
    is_output = general >= setup.n_max * setup.bounds.qu
    n_u = rows.shape[1]
    slack = np.where(is_output, -OVERSHOOT_UNIT_M, 0.0)[:, None]
    A = np.vstack(
        [
            np.hstack([rows, slack]),
            np.hstack([rows[is_output], np.full((np.count_nonzero(is_output), 1), OVERSHOOT_UNIT_M)]),
            np.append(np.zeros(n_u), 1.0)[None, :],
        ]
    )
    H = np.zeros((n_u + 1, n_u + 1))
    H[:n_u, :n_u] = FALLBACK_ENERGY_WEIGHT * H_violation
    H[n_u, n_u] = 2.0
    n_simple = setup.n_max * setup.bounds.qu if setup.bounds.e_is_identity else 0
    return DenseQP(H, A, np.zeros(n_simple + A.shape[0], np.int32))
