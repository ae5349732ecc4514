"""Input-gain and damping adaptation: the plant's model error estimated while moving, and removed.

The offset-free estimate d^ treats a model error as a constant input disturbance. A plant whose
mass or damping differs from the model's is not that: its error is an input disturbance that
follows the motion, g u + h v (gain error g on the current u, damping error h on the velocity v),
so d^ lags it and the planner, which holds d^ constant over the horizon, is wrong exactly where the
plan changes fastest: the last samples before the arrival (a 30 % damping error put the default
motor 115 um off at the requested arrival, with the disturbance estimate 0.2 A stale).

While a move is active this module fits the plant's error to that structure, by recursive least
squares on what d^ shows of it:

    d^_k - d^_0 - H[u - w]_k = g H[u]_k + h H[v^]_k + c H[1]_k

H is the estimator's own response from an input disturbance to d^ (a copy of the estimator run on
a copy of the model, per regressor), so the fit is not biased by the estimate's lag; u - w is the
correction applied so far (the fit is of the plant, not of what is left). The filters start from
rest at each move, when d^ is d^_0 (the estimate at rest), and c takes what the constant part differs
from it (cogging, a Coulomb level off the model's). Then the current applied for the planner's input w is

    u = (w - h v^) / (1 + g)

so that the plant with the correction behaves as the model the planner plans with (w is what the
estimator and the planner see as the input), while the move is active (K* > 0). After the arrival
only the gain is corrected, u = w / (1 + g): at rest h v^ would only turn the velocity estimate's
noise into current (measured on the motor with 10 noise seeds: h v^ corrected after the arrival too,
a 0.05 m move hunted at 8.9 um RMS; while moving only, 0.9 um), while without the gain the current
that breaks a carriage away from rest would be in the model's units, not the plant's
(:mod:`controller.friction`, "the arrival"). On the nominal plant g = h = 0 and nothing changes; g and h
are kept inside a trust range.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["Adaptation"]

_GAIN_RANGE = (-0.5, 1.0)
"""g is kept in this range (a plant with half or twice the model's gain)."""

_DAMPING_RANGE = 1.0
"""|h| is kept below this many times the model's own damping current per velocity."""

_NOISE_VARIANCE = 1.0
"""Variance [A^2] given to what the fit does not explain (cogging, friction off its model, noise).
Large on purpose: against the prior (0.5 on g) it makes the fit cautious, most of the way to the
plant's error within one move but never a jump. The gain it finds is rough: its error at the end of
a move is 0.12 RMS over the issue-11 class at random (benchmarks/grid_stick_slip_random.py), as large
as the gain error itself, and better on long moves (correlation 0.50 above 1 cm). A surer fit does
not find it better: 0.3 A^2 gave 0.13 RMS, met 0.7 points more of the class (2700 runs) but put the
0.05 m grid move 7.1 um off at the arrival instead of 2.7 um and settled it 0.41 s after the arrival
instead of 0.19 s (seeds 1-10); fits of 0.25 .. 0.0025 A^2, when the correction still acted after
the arrival, followed cogging and stick-slip and hunted (mass 6 kg: 5-7 um RMS instead of 0.24 um,
benchmarks/grid_stick_slip.py). On the exact structure it finds g and h to 1 % with 0.0025 A^2
(tests/controller/test_adaptation.py)."""

_OFFSET_PRIOR = 50.0
"""Initial standard deviation of c [A]: uninformative, so that a constant (a friction step at the
start of the move, the cogging's mean) goes to c and not to g or h, which share its direction early
in a move. With 0.5 A the flexible axis's 0.2 A Coulomb friction (not modelled there) went to g and h
and the corrected move arrived 522 um off; with 50 A it arrives as without the fit (0.6 um)."""

_PRIOR = 0.5
"""Initial standard deviation of g and c (A per A, A), and of h as a fraction of the model's damping."""


class Adaptation:
    """Recursive least-squares fit of [g, h, c] and the corrected current (single input and output).

    Attributes the C export reads: ``A``, ``B``, ``C`` (the model), ``velocity_row`` (v^ on x~),
    ``prior`` (the fit's initial variances of g, h, c), ``gain_range``, ``damping_limit`` (|h|) and
    ``u_range`` (the current's bounds).
    """

    def __init__(
        self,
        model: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
        estimate: NDArray[np.float64],
        y_index: int,
        velocity_row: NDArray[np.float64],
        u_range: tuple[float, float],
    ) -> None:
        """``model`` (A, B, C); ``estimate`` the estimator's map on the sample vector
        [x~ | u_prev | y | y_ref] (na, nv); ``y_index`` where y sits in it; ``velocity_row`` v^ on x~;
        ``u_range`` the current's bounds (the corrected current is clipped into them)."""
        A, B, C = model
        self.A, self.B, self.C = A, B.ravel().copy(), C.ravel().copy()
        n, na = A.shape[0], estimate.shape[0]
        # the filters as one linear map on the stacked [model state; estimate] (n + na, 4): the model
        # p+ = A p + B phi, then the estimator on y = C p+ with no known input:
        # x~+ = E_x x~ + E_y C (A p + B phi)
        E_x, E_y = estimate[:, :na], estimate[:, y_index]
        self._T = np.block([[A, np.zeros((n, na))], [np.outer(E_y, self.C @ A), E_x]])
        self._b = np.concatenate([self.B, E_y * float(self.C @ self.B)])
        self._d = n + n  # the filtered d^ in the stacked state (d follows the n states of x~)
        self.velocity_row = velocity_row
        damping = steady_damping(A, B, velocity_row)
        self.damping_limit = _DAMPING_RANGE * damping
        s_h = _PRIOR * damping if math.isfinite(damping) else 1.0
        self.prior = (_PRIOR * _PRIOR, s_h * s_h, _OFFSET_PRIOR * _OFFSET_PRIOR)
        self.gain_range = _GAIN_RANGE
        self.u_range = u_range
        self.reset()

    def reset(self) -> None:
        """No fit yet (the start of a run): g = h = c = 0 with the prior variances."""
        self._filters = np.zeros((self._T.shape[0], 4))  # the regressor filters: u, v^, 1, u - w
        self.theta = [0.0, 0.0, 0.0]
        p = self.prior
        self._P = [[p[0], 0.0, 0.0], [0.0, p[1], 0.0], [0.0, 0.0, p[2]]]
        self._last: tuple[float, float, float] | None = None  # u, v^, u - w of the last sample
        self._d0 = 0.0  # d^ when the filters started

    def restart_filters(self, d_hat: float) -> None:
        """A new move, from rest with the estimate ``d_hat``: the regressor filters start from rest
        and d^ is counted from d_hat (the filters' response is to what changes from here; the fit of
        g and h is kept, c is what the constant part differs from d_hat)."""
        self._filters[:] = 0.0
        self._last = None
        self._d0 = d_hat

    def velocity(self, x_hat: NDArray[np.float64]) -> float:
        return float(self.velocity_row @ x_hat)

    def update(self, d_hat: float) -> None:
        """Filter the last sample's regressors through H and add the sample to the fit."""
        if self._last is None:
            return
        u, v, du = self._last
        self._filters = filters = self._T @ self._filters + np.outer(self._b, (u, v, 1.0, du))
        psi = filters[self._d].tolist()
        self._rls(psi[:3], d_hat - self._d0 - psi[3])

    def _rls(self, psi: list[float], z: float) -> None:
        """One recursive least-squares step (no forgetting: the plant's parameters are constant)."""
        P, th = self._P, self.theta
        Pp = [P[i][0] * psi[0] + P[i][1] * psi[1] + P[i][2] * psi[2] for i in range(3)]
        denom = _NOISE_VARIANCE + psi[0] * Pp[0] + psi[1] * Pp[1] + psi[2] * Pp[2]
        k = [p / denom for p in Pp]
        err = z - (th[0] * psi[0] + th[1] * psi[1] + th[2] * psi[2])
        self.theta = [th[i] + k[i] * err for i in range(3)]
        self._P = [[P[i][j] - k[i] * Pp[j] for j in range(3)] for i in range(3)]

    def gain(self) -> float:
        """The fitted gain error g, inside its trust range."""
        return min(max(self.theta[0], self.gain_range[0]), self.gain_range[1])

    def correct(self, w: float, v_hat: float) -> float:
        """The current that makes the plant behave as the model under the planner's input w (inside the bounds)."""
        h = min(max(self.theta[1], -self.damping_limit), self.damping_limit)
        u = (w - h * v_hat) / (1.0 + self.gain())
        return min(max(u, self.u_range[0]), self.u_range[1])

    def correct_gain(self, w: float) -> float:
        """After the arrival: the gain correction alone, w / (1 + g) (inside the bounds)."""
        u = w / (1.0 + self.gain())
        return min(max(u, self.u_range[0]), self.u_range[1])

    def record(self, u: float, v_hat: float, w: float) -> None:
        """What this sample applied (u), estimated (v^) and planned (w), for the next update."""
        self._last = (u, v_hat, u - w)

    def pause(self) -> None:
        """No regression sample from this sample (held, or the requested time is up)."""
        self._last = None


def steady_damping(A: NDArray[np.float64], B: NDArray[np.float64], velocity_row: NDArray[np.float64]) -> float:
    """The model's current per steady velocity, 1 / (steady velocity under a unit current); inf
    when a unit current gives no steady velocity (a plant without an integrator)."""
    n = A.shape[0]
    x = np.zeros(n)
    Bv = B.ravel()
    for _ in range(5000):
        x = A @ x + Bv
    v = float(velocity_row[:n] @ x)
    return 1.0 / v if v > 0.0 and math.isfinite(v) else math.inf
