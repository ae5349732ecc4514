"""Coulomb friction as a known disturbance, and the hold of a carriage that static friction keeps at rest.

On a stick-slip axis the input disturbance is d = cog(x) - sign(v) Fc while moving, and at rest
anything that the static band |u + cog(x)| <= Fs holds. An integrating disturbance estimate alone
must climb through the whole band (2 Fc) at every stop and reversal, and at rest it is
unobservable. With the Coulomb level Fc known (model file ``[friction] coulomb_A`` or the setting
``friction_coulomb``), the controller models it:

- **moving** (the approach): the friction is the known disturbance -Fc s with s the direction of
  travel (the sign of the estimated velocity when it exceeds ``rest_velocity``, else the sign of the
  remaining error y_ref - y^). It enters the estimator's model input (so d^ estimates only what is
  left: cogging and model mismatch) and the planner's disturbance (so the plan adds +Fc s to its
  current and stays energy-optimal for the now linear remainder).
  A Coulomb level set too high makes that known term a relay, (Fc^ - Fc) sign(v), that sustains a
  limit cycle around the set point (+-100 um with Fc = 0.21 A against Fc^ = 0.30 A). So after the
  arrival (K* = 0) each reversal of the motion scales the level compensated while moving by 0.85,
  down to Fc^/2; from rest the full Fc^ is compensated (the carriage must break away), and each new
  move restores it. With ``rest_decay`` (setting ``friction_rest_decay``) the decayed level, down to
  0.7 Fc^, is compensated from rest too: the full Fc^ from rest is a kick of Fc^ - Fs past a lower
  breakaway level, a jump of 20-40 um in one sample, and that kick is what keeps the 0.21 A axis
  cycling (20.5-25.5 um RMS on noise seeds 1-10; with it at most 1.0 um, settled 0.11 s after the
  arrival). A breakaway level above Fc^ then has to be reached by the estimate alone (0.36 A: 25 um
  RMS against 8.7 um), so it is a setting.
- **hold**: once no move is active (K* = 0), the estimated error is inside 2 ``hold_band`` and the
  estimated speed below ``rest_velocity``, the carriage is held by static friction. The input is then
  the least-norm current the band holds, u = clip(0, -d^ - Fc/2, -d^ + Fc/2) (0 unless the cogging
  estimate exceeds Fc/2), and static friction is the known disturbance that makes the model rest
  (-(u + d^)), so d^ does not integrate while stuck. The hold ends with a new move, or when the mean
  of the measurements since the hold began is off the set point by more than the band and by more
  than 3 standard errors of that mean (a carriage stuck off target, or pushed away): then the
  correction is planned as a move. A carriage held at rest does not move, so the spread of a hold's
  measurements is the measurement noise: its standard deviation sigma^, from the longest hold so far
  (at least 10 samples; the run's first hold, at rest before the first move, gives it), is taken from
  the spread of their second differences (6 sigma^2 for white noise), which a carriage that drifts
  at a constant acceleration does not widen (a plant without static friction, a model file's
  Coulomb level near 0: the `paper` plant's servo hold drifted 318 um, whose plain spread widened
  the band to 45-70 um and the run to 38 um RMS). It sets the
  standard error of that test and widens the band to max(``hold_band``, sigma^). Before sigma^ is
  known the test uses the hold's own spread, at 5 standard errors (so few samples give a poor spread).
  Why the noise sets the band: a correction from rest cannot be finer than a few micrometres (the
  breakaway threshold is uncertain by the cogging estimate's error), so correcting a carriage that
  rests within one noise standard deviation of the set point pushes it out more often than in. With
  2 um noise the issue-11 class at random (benchmarks/grid_stick_slip_random.py, 6 seeds) met every
  target in 55 % of the runs with the 1 um band and the 5-standard-error test, 69 % with these.
- **the end of a hold**: a held carriage is at rest where its measurements are, known to sigma^/sqrt(n)
  after n samples, while the state estimate, at 30 Hz, carries about one sigma^ of the last
  measurement. So when a hold ends (a new move, or its mean off the set point) and its measurements
  are those of a carriage at rest (their spread at most 2 sigma^), the estimate is set at rest at
  their mean (``rest_state``: the model's state at rest per unit of output) before the plan starts
  from it. The correction of a carriage stuck off target is then planned from where it is: on the
  issue-11 class at random (friction known, 6 seeds on three draws, 2700 runs) 86.1 -> 88.9 % of the
  runs meet every target (158 fixed, 83 broken; 1 um noise 81 -> 87 %, 2 um 67 -> 74 %).
- **the arrival** (with the adaptation, :mod:`controller.adaptation`): the Coulomb level and the
  static band are currents of the plant, while the planner and the estimator work in the model's
  units, in which the plant's current counts 1 + g times (g the fitted gain error). While moving that
  difference, -g Fc s, is constant and d^ takes it. From the arrival on, the level is Fc (1 + g) in
  the model's units, d^ gives up -g Fc s (:meth:`FrictionModel.arrive`) and the current applied is
  w / (1 + g), so the current that breaks the carriage away from rest is Fc - cog(x) of the plant, not
  of the model: with a mass 17 % above the plant's default, a carriage stuck 3 um short was pushed
  with 0.15 A for 0.23 s before it broke away (d^ 0.05 A too high), and is now corrected at the first
  sample. On the robustness grid (seeds 1-10) the seeds settling later than 0.2 s after the arrival
  went from 77 to 66 of 240 (README, "From the arrival the friction is in the plant's units").
- **landing** (opt-in, ``friction_landing``; :mod:`controller.landing`): after the arrival, a carriage
  that breaks away from rest (its measurement jumps) is landed on the set point from the motion
  instead of being corrected by the plan, and then held.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .landing import Landing

__all__ = ["FrictionModel"]

_ENTRY = 2.0
"""The hold begins inside this many hold bands of estimated error (noisier than the mean that ends it)."""

_SIGNIFICANCE = 5.0
"""Before the noise is known, the hold ends only when the mean error exceeds this many standard errors
of the mean from the hold's own spread: the test is repeated every sample on a spread of a few
samples, so 3 would end a hold on the target by chance (seen with 2 um noise)."""

_KNOWN_SIGNIFICANCE = 3.0
"""With the noise known (sigma^), this many standard errors sigma^ / sqrt(n). The band (at least
sigma^ off) keeps a long hold on the target from ending by chance: at n samples it is sqrt(n)
standard errors."""

_NOISE_SAMPLES = 10
"""A hold gives the noise's standard deviation from this many samples on."""

_NOISE_BANDS = 1.0
"""The band is at least this many noise standard deviations."""

_DECAY = 0.85
"""After the arrival, each reversal of the motion scales the level compensated while moving by this."""

_FLOOR = 0.5
"""... down to this fraction of ``coulomb`` (restored at the next move)."""

_REST_DECAY_FLOOR = 0.7
"""The floor with ``rest_decay``: the lower end of the class's Coulomb levels (Fc^ +- 30 %). The decayed
level is then also what starts a carriage from rest, and a floor below any real level would leave the
estimate to integrate the rest at every start."""

_MIN_HOLD_SAMPLES = 5
"""Samples of a hold before its mean measurement may end it."""

_REST_SPREAD = 2.0
"""A hold's measurements are those of a carriage at rest when their standard deviation is at most this many
sigma^ (a carriage that moved while held, on a plant without static friction, spreads them wider): the estimate
is then set at rest at their mean when the hold ends. For 5 samples of white noise, 4 sigma^2 is exceeded with
probability 0.003."""


def _sign(value: float) -> float:
    return 1.0 if value > 0.0 else -1.0 if value < 0.0 else 0.0


class FrictionModel:
    """The known friction disturbance of each sample (single input and output) and the hold state."""

    def __init__(
        self,
        coulomb: float,
        hold_band: float,
        rest_velocity: float,
        rows: NDArray[np.float64],
        landing: Landing | None = None,
        rest_decay: bool = False,
        rest_state: NDArray[np.float64] | None = None,
    ):
        """``rows`` (2, n + 1): the estimated output and velocity on the augmented estimate [x^; d^];
        ``landing``: land a carriage that breaks away after the arrival (:mod:`controller.landing`);
        ``rest_decay``: from rest after the arrival, compensate the decayed level, not the full one;
        ``rest_state`` (k,): the first k states of the estimate at rest at output 1, with no net input
        (None: the model does not rest at every output, and a hold's end leaves the estimate as it is)."""
        self.coulomb, self.hold_band, self.rest_velocity = coulomb, hold_band, rest_velocity
        self._rows = rows
        self.rest_state = rest_state
        self._d_index = rows.shape[1] - 1
        self.holding = True
        self._first = self._sum = self._sum_sq = 0.0  # of the measurements since the hold began
        self._count = 0
        self._last = (0.0, 0.0)  # the last two deviations from the first
        self._d2_sum = self._d2_sum_sq = 0.0  # and their second differences
        self.level = coulomb  # compensated while moving
        self.direction = 0.0  # of the last motion
        self.known = 0.0
        """The known disturbance of the last sample (to add to its input in the next estimate)."""
        self.landing = landing
        self.rest_decay = rest_decay
        self.floor = _REST_DECAY_FLOOR if rest_decay else _FLOOR
        self.last_input = 0.0
        """The input of the last sample (the controller sets it): a breakaway's tells the friction."""
        self.noise_std = 0.0
        """The measurement noise's standard deviation seen at rest (0: not yet known)."""
        self._noise_count = 0  # the samples it is from (the longest hold so far)
        self.scale = 1.0
        """The plant's current in the model's units, 1 + g, from the arrival on (1 while a move is active)."""

    def reset(self) -> None:
        """At rest, held (the start of a run)."""
        self._start_hold()
        self.level, self.direction, self.known, self.last_input = self.coulomb, 0.0, 0.0, 0.0
        self.noise_std, self._noise_count, self.scale = 0.0, 0, 1.0
        if self.landing is not None:
            self.landing.reset()

    def _hold_broken(self, y: float, y_ref: float) -> bool:
        """Add a measurement to the hold's; True when their mean is significantly off the set point."""
        if self._count == 0:
            self._first = y
        dy = y - self._first  # deviations from the first: no cancellation at 0.2 m positions
        self._count += 1
        self._sum += dy
        self._sum_sq += dy * dy
        n = self._count
        if n >= 3:  # the second difference: white noise gives it 6 sigma^2, a constant acceleration nothing
            d2 = dy - 2.0 * self._last[0] + self._last[1]
            self._d2_sum += d2
            self._d2_sum_sq += d2 * d2
        self._last = (dy, self._last[0])
        noise = self.noise_std  # from before this sample
        if n >= _NOISE_SAMPLES and n > self._noise_count:
            m = n - 2
            spread = (self._d2_sum_sq - self._d2_sum * self._d2_sum / m) / (m - 1)
            self.noise_std, self._noise_count = math.sqrt(max(spread, 0.0) / 6.0), n
        if n < _MIN_HOLD_SAMPLES:
            return False
        mean = self._sum / n
        variance = max(self._sum_sq / n - mean * mean, 0.0)
        off = abs(y_ref - self._first - mean)
        if noise > 0.0:
            return off > self.band() and off > _KNOWN_SIGNIFICANCE * noise / math.sqrt(n)
        return off > self.band() and off > _SIGNIFICANCE * math.sqrt(variance / (n - 1))

    def band(self) -> float:
        """The hold band: ``hold_band``, or the noise's standard deviation when that is wider."""
        return max(self.hold_band, _NOISE_BANDS * self.noise_std)

    def arrive(self, gain: float, x_hat: NDArray[np.float64]) -> None:
        """The first sample after a move, with the fitted gain error ``gain``: the level in the model's
        units, and d^ (in ``x_hat``) without the -g Fc s it took while moving."""
        self.scale = 1.0 + gain
        x_hat[self._d_index] += gain * self.coulomb * self.direction

    def _start_hold(self) -> None:
        self.holding = True
        self._first = self._sum = self._sum_sq = 0.0
        self._count = 0
        self._last = (0.0, 0.0)  # the last two deviations
        self._d2_sum = self._d2_sum_sq = 0.0  # of their second differences

    def disturbance(
        self, x_hat: NDArray[np.float64], y: float, y_ref: float, k_star: int
    ) -> tuple[float, float | None]:
        """The known disturbance for the plan of this sample, and the hold input (None when moving), from
        the augmented estimate [x^; d^], the measurement, the set point and the remaining motion time."""
        y_hat, speed = (self._rows @ x_hat).tolist()
        d_hat = float(x_hat[self._d_index])
        error = y_ref - y_hat
        if k_star > 0:
            self.scale = 1.0
        landing = self.landing
        if landing is not None:
            if k_star > 0:
                landing.reset()
            elif not self.holding:
                step = landing.step(y, y_ref, speed, self.rest_velocity, self.last_input, self.level)
                if step is not None:
                    acting, u, landed = step
                    self.known = acting - d_hat  # the estimator sees the acting disturbance
                    if landed:
                        self._start_hold()
                    return self.known, u
        was_holding = self.holding
        self._update_hold(error, speed, y, y_ref, k_star)
        if was_holding and not self.holding and self._rest_at(x_hat):
            y_hat, speed = (self._rows @ x_hat).tolist()
            error = y_ref - y_hat
        if self.holding:
            half = 0.5 * self.coulomb * self.scale
            u_hold = min(max(0.0, -d_hat - half), -d_hat + half)
            self.known = -(u_hold + d_hat)
            return self.known, u_hold
        moving = abs(speed) > self.rest_velocity
        direction = _sign(speed if moving else error)
        if k_star > 0:
            self.level = self.coulomb
        elif moving and self.direction and direction != self.direction:
            self.level = max(_DECAY * self.level, self.floor * self.coulomb)
        if moving:
            self.direction = direction
        self.known = -(self.level if moving or self.rest_decay else self.coulomb) * direction * self.scale
        return self.known, None

    def _rest_at(self, x_hat: NDArray[np.float64]) -> bool:
        """At the end of a hold whose measurements are a carriage's at rest: ``x_hat`` at rest at their mean."""
        n, rest = self._count, self.rest_state
        if rest is None or n < _MIN_HOLD_SAMPLES or self.noise_std <= 0.0:
            return False
        mean, spread = self._sum / n, _REST_SPREAD * self.noise_std
        if self._sum_sq / n - mean * mean > spread * spread:
            return False
        x_hat[: rest.size] = rest * (self._first + mean)
        return True

    def _update_hold(self, error: float, speed: float, y: float, y_ref: float, k_star: int) -> None:
        """End the hold (a new move, or a significant mean error), or begin one (arrived and at rest)."""
        if self.holding:
            if k_star > 0 or self._hold_broken(y, y_ref):
                self.holding = False
        elif k_star == 0 and abs(error) <= _ENTRY * self.band() and abs(speed) <= self.rest_velocity:
            self._start_hold()
            self._hold_broken(y, y_ref)
