"""Landing a carriage that breaks away from rest on the set point, from the motion (opt-in: ``friction_landing``).

With a breakaway level Fs above the Coulomb level Fc and a zero-order hold at dt, a stuck carriage
cannot move less than k (Fs - Fc) dt^2 / 2 (k = Kf/m): 12.5 um at Fs = 1.2 Fc, 31 um at 1.5 Fc on the
`motor` axis. When the integrating disturbance estimate finally pushes it past Fs, it jumps that far
in one sample while the estimator still believes it at rest (its velocity lags the jump), so the
plan keeps pushing and the carriage sticks on the other side: a stick-slip limit cycle (8.7 um RMS at
Fs = 0.36 A). The jump itself tells what the estimator does not know yet:

- the carriage was at rest (its measurements stayed put) and moved ``delta`` in the sample under the
  constant current u_b: a constant force from rest gives x = a phi2(dt), v = a phi1(dt) with
  phi1 = (1 - e^(-alpha t))/alpha, phi2 = (t - phi1)/alpha (alpha the damping rate of the model's
  velocity pole), so the speed now is v = delta phi1/phi2 (about 2 delta/dt) and the net acceleration
  of that sample a_b = delta/phi2, whatever Fs was;
- with the gain k = C B / phi2 of the model, the acting disturbance along the motion is
  d = a_b/k - u_b (cogging and Coulomb friction together), so the current for any other acceleration
  is known.

The carriage is then landed on the set point from the motion, one sample at a time, on the
measurements: when the set point is inside the stopping reach of this sample (the stop takes at most
dt: v^2/(2 D) >= v/dt), the current decelerates it at v^2/(2 D) (plus half the damping) so that it stops
there, kept inside the static band (a current within 0.8 of the breakaway's |u_b + cog|, so it sticks);
when the set point is farther, the current brings the carriage to a speed 1.5 x 2 D/dt at the next
sample, inside that reach; a carriage already past the set point is braked by friction alone
(u + cog = 0, which also holds it). The landing ends in a hold (:mod:`controller.friction`).
"""

from __future__ import annotations

import math

import numpy as np

from .model import LTIModel

__all__ = ["Landing"]

_JUMP = 11.0
"""A breakaway moves the measurement this many hold bands (and 4 spreads of the measurements at rest)
at once: a breakaway at Fs = 1.2 Fc jumps 13-14 um on the `motor` axis, while a creep at the Coulomb
level (2-4 um a sample, up to 9.5 um at the time-optimal limit) is left to the planner, which lands it."""

_SPREADS = 4.0
_BRAKE = 0.8
"""The landing current stays within this fraction of the breakaway's static band."""

_REACH = 1.5
"""Far from the set point, the speed at the next sample is this many times the least that stops in one."""

_MAX_SAMPLES = 10
"""A landing lasts at most this many samples (then it stops where it is)."""


def _velocity_rate(model: LTIModel) -> float:
    """The damping rate alpha (1/s) of the model's stable real pole nearest 1 (0: a double integrator)."""
    poles = np.linalg.eigvals(model.A)
    real = [float(p.real) for p in poles if abs(p.imag) < 1e-12 and 0.0 < p.real < 1.0 - 1e-9]
    return -math.log(max(real)) / model.dt if real else 0.0


class Landing:
    """Detects a breakaway from rest and lands the carriage (single input, the undelayed plant model)."""

    def __init__(self, model: LTIModel, hold_band: float):
        if model.n != 2 or model.m != 1 or model.p != 1:
            raise ValueError(
                f"friction_landing: expected a rigid axis model (2 states, 1 input, 1 output) but found "
                f"{model.n} states, {model.m} inputs, {model.p} outputs"
            )
        self.dt, self.alpha = model.dt, _velocity_rate(model)
        if self.alpha > 0.0:
            self.phi1 = -math.expm1(-self.alpha * self.dt) / self.alpha
            self.phi2 = (self.dt - self.phi1) / self.alpha
        else:
            self.phi1, self.phi2 = self.dt, 0.5 * self.dt * self.dt
        self.gain = float((model.C @ model.B)[0, 0]) / self.phi2
        """k: acceleration per unit input (output units/s^2)."""
        self.jump = _JUMP * hold_band
        self.active = False
        self.landings = 0
        """Breakaways landed since the controller was built (a diagnostic)."""
        self.reset()

    def reset(self) -> None:
        """Nothing at rest known, no landing (a new move, or the start of a run)."""
        self.active = False
        self._n = 0
        self._first = self._sum = self._sum_sq = 0.0
        self._s = self._v = self._a = self._u = self._d = 0.0
        self._samples = 0

    def _broke_away(self, y: float, speed: float, rest_velocity: float) -> float:
        """Track the measurements at rest; the jump of ``y`` away from them (0: none)."""
        n = self._n
        if n >= 1:
            mean = self._sum / n
            spread = math.sqrt(max(self._sum_sq / n - mean * mean, 0.0) * n / (n - 1)) if n >= 3 else 0.0
            jump = y - self._first - mean
            if abs(jump) > max(self.jump, _SPREADS * spread):
                self._n = 0
                return jump
        if abs(speed) > rest_velocity:
            self._n = 0
            return 0.0
        if self._n == 0:
            self._first, self._sum, self._sum_sq = y, 0.0, 0.0
        dy = y - self._first  # deviations from the first: no cancellation at 0.2 m positions
        self._n += 1
        self._sum += dy
        self._sum_sq += dy * dy
        return 0.0

    def step(
        self, y: float, y_ref: float, speed: float, rest_velocity: float, last_input: float, level: float
    ) -> tuple[float, float, bool] | None:
        """After the arrival, not held: None, or (the acting disturbance, the input, landed) of this sample.
        ``speed`` is the estimated one, ``last_input`` the input of the last sample, ``level`` the
        Coulomb level compensated while moving."""
        if not self.active:
            jump = self._broke_away(y, speed, rest_velocity)
            if jump == 0.0:
                return None
            s = 1.0 if jump > 0.0 else -1.0
            self.active, self._samples, self._s = True, 0, s
            self.landings += 1
            self._a = abs(jump) / self.phi2  # net acceleration of the breakaway sample, along s
            self._v = abs(jump) * self.phi1 / self.phi2
            self._u = s * last_input  # the breakaway input, along s
            self._d = self._a / self.gain - self._u  # the acting disturbance, along s
        s, v, a, u_b, k = self._s, self._v, self._a, self._u, self.gain
        self._samples += 1
        distance = s * (y_ref - y)
        cog = self._d + level  # along s: the acting disturbance less the Coulomb friction
        landed = True
        if distance <= 0.0:
            accel = a - k * (cog + u_b)  # u + cog = 0: friction alone brakes, and holds
        elif v * v / (2.0 * distance) < v / self.dt and self._samples <= _MAX_SAMPLES:
            accel = self._towards(distance, v, k * level)
            landed = False
        else:
            accel = -v * v / (2.0 * distance) + 0.5 * self.alpha * v
        u = u_b + (accel - a) / k
        if landed:
            band = _BRAKE * abs(u_b + cog)
            u = min(max(u, -cog - band), -cog + band)
            self.active = False
        return s * self._d, s * u, landed

    def _towards(self, distance: float, v: float, most: float) -> float:
        """The net acceleration (at most ``most``) that brings the speed at the next sample to
        ``_REACH`` times the least that stops in one sample: v' = 2 c D'/dt; the speed is predicted."""
        decay = math.exp(-self.alpha * self.dt)
        c = _REACH / self.dt
        accel = (2.0 * c * (distance - v * self.phi1) - v * decay) / (self.phi1 + 2.0 * c * self.phi2)
        accel = min(accel, most)
        self._v = v * decay + accel * self.phi1
        return accel
