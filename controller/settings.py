"""Settings of the controllers and of their state estimator (dataclasses, validated on construction).

Sizes that depend on the model (for example the length of a vector of bounds) are checked when the
controller is built by :func:`controller.make_controller`; everything else is checked here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .errors import SettingsError

__all__ = ["EstimatorSettings", "ControllerSettings", "BACKENDS", "GAIN_FORMS", "ARRAY"]

BACKENDS = ("fast", "daqp", "osqp")
"""QP backends: ``"fast"`` (default) = closed-form least-norm candidate per horizon, checked against
every bound with one matrix-vector product, and the exact dense active-set solver DAQP only when a
bound binds; ``"daqp"`` = DAQP on the condensed QP for every horizon probed; ``"osqp"`` = OSQP on the
condensed QP, one problem per horizon factorised once (a sample changes only vectors), warm-started,
its feasibility answers verified exactly (see :mod:`controller.qp`)."""

GAIN_FORMS = ("predictor", "filter")
"""``"predictor"``: poles of A~ - L C~ (the paper's L); ``"filter"``: the gain of the correction step
Eq. (4), poles of (I - L C~) A~. The two are related by L_filter = inv(A~) L_predictor."""

MAX_INPUT_DELAY = 10
"""The longest input delay a controller models, in samples."""

ARRAY = "array"
"""In a ``TOML_TYPES`` table: a number, a list of numbers or a list of equal-length rows (a matrix)."""


def _finite_array(name: str, value: Any) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise SettingsError(f"{name}: expected finite numbers but found {value!r}")
    return arr


def _check_weight(name: str, value: Any, *, definite: bool) -> None:
    arr = _finite_array(name, value)
    if arr.ndim == 0:
        ok = arr > 0.0 if definite else arr >= 0.0
    elif arr.ndim == 2 and arr.shape[0] == arr.shape[1] and np.allclose(arr, arr.T):
        eig = np.linalg.eigvalsh(arr)
        ok = eig.min() > 0.0 if definite else eig.min() >= -1e-12 * max(1.0, eig.max())
    else:
        raise SettingsError(f"{name}: expected a scalar or a symmetric square matrix but found {value!r}")
    if not ok:
        kind = "positive definite" if definite else "positive semi-definite"
        raise SettingsError(f"{name}: expected a {kind} weight but found {value!r}")


def _check_bounds(lo_name: str, lo_value: Any, hi_name: str, hi_value: Any) -> None:
    lo, hi = np.array(lo_value, dtype=float), np.array(hi_value, dtype=float)
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
        raise SettingsError(f"{lo_name}, {hi_name}: expected numbers but found {lo.tolist()}, {hi.tolist()}")
    try:
        ok = bool(np.all(lo < hi))
    except ValueError:  # shapes that do not broadcast
        ok = False
    if not ok:
        raise SettingsError(
            f"{lo_name} < {hi_name}: expected lower below upper but found {lo.tolist()} and {hi.tolist()}"
        )


def _check_friction(coulomb: Any, band: Any, rest: Any) -> None:
    for name, v, allow_zero in (
        ("friction_coulomb", coulomb, True),
        ("friction_hold_band", band, False),
        ("friction_rest_velocity", rest, True),
    ):
        if v is None and name == "friction_coulomb":
            continue
        ok = isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and np.isfinite(v)
        if not ok or v < 0.0 or (v == 0.0 and not allow_zero):
            expected = "a number >= 0 (0 = off)" if name == "friction_coulomb" else "a positive number"
            if name == "friction_rest_velocity":
                expected = "a number >= 0"
            raise SettingsError(f"{name}: expected {expected} but found {v!r}")


def _stable_poles(value: Any) -> tuple[complex, ...]:
    p = np.array(value, dtype=complex).ravel()
    if p.size == 0 or not np.all(np.isfinite(p)) or np.any(np.abs(p) >= 1.0):
        raise SettingsError(f"poles: expected stable discrete poles (|z| < 1) but found {value!r}")
    return tuple(complex(z) for z in p)


def _check_covariance(name: str, value: Any) -> None:
    """A scalar, a diagonal (vector) or a matrix with no negative variance."""
    q = _finite_array(name, value)
    if np.any(np.diag(np.atleast_2d(q)) < 0) if q.ndim == 2 else np.any(q < 0):
        raise SettingsError(f"{name}: expected a positive semi-definite covariance but found {value!r}")


@dataclass(frozen=True)
class EstimatorSettings:
    """How the Luenberger gain of Eq. (3)-(4) is obtained.

    Exactly one source wins: an explicit ``gain``, else explicit ``poles``, else a steady-state
    Kalman filter from ``kalman_q`` and ``kalman_r``, else pole placement at ``bandwidth_hz`` (the
    default). Setting more than one of ``gain``, ``poles`` and the Kalman pair is an error.

    EOMPC has no disturbance states: a gain, poles or a Kalman ``kalman_q`` sized for the augmented
    model (n + nd states) cannot apply to it, so EOMPC then places its estimator at ``bandwidth_hz``
    instead; a gain, poles or ``kalman_q`` sized for its n states are used as given. The resulting
    poles are always reported by ``Controller.estimator_poles``.
    """

    TOML_TYPES: ClassVar[Mapping[str, object]] = {
        "bandwidth_hz": float,
        "poles": ARRAY,
        "gain": ARRAY,
        "gain_form": str,
        "kalman_q": ARRAY,
        "kalman_r": ARRAY,
    }
    """How a scenario file (TOML) writes each setting: the settings a file can reach, the type its
    value is read as (:data:`ARRAY`: a number, a list or a matrix, read as floats and tuples). Where
    the default is None, an empty list ``[]`` stands for None (TOML has no null)."""

    bandwidth_hz: float = 13.5
    """Pole placement: every estimator pole on the circle |z| = exp(-2 pi f dt), i.e. every error
    mode decays at 2 pi f rad/s, spread in angle by 15 degrees steps symmetric about the real axis
    (distinct poles; the paper's L has this pattern at about 13.5 Hz)."""

    poles: tuple[complex, ...] | None = None
    """Explicit discrete-time estimator poles (one per augmented state), placed with scipy."""

    gain: Any = None
    """Explicit gain, one row per augmented state and one column per output; see ``gain_form``."""

    gain_form: str = "predictor"
    """Form of ``gain``: ``"predictor"`` (poles of A~ - L C~, as the paper's L) or ``"filter"``
    (the correction gain of Eq. 4 as is)."""

    kalman_q: Any = None
    """Process-noise covariance of the augmented state for a steady-state Kalman filter: a scalar
    (times I), a vector (diagonal) or a matrix."""

    kalman_r: Any = None
    """Measurement-noise covariance (scalar or p x p matrix), e.g. (0.5e-6)**2 m^2 for the paper."""

    def __post_init__(self) -> None:
        bw = self.bandwidth_hz
        if not isinstance(bw, (int, float, np.floating)) or not np.isfinite(bw) or bw <= 0.0:
            raise SettingsError(f"bandwidth_hz: expected a positive number of Hz but found {bw!r}")
        if self.gain_form not in GAIN_FORMS:
            raise SettingsError(f"gain_form: expected one of {GAIN_FORMS} but found {self.gain_form!r}")
        if (self.kalman_q is None) != (self.kalman_r is None):
            raise SettingsError(
                "kalman_q, kalman_r: expected both or neither but found "
                f"kalman_q={self.kalman_q!r}, kalman_r={self.kalman_r!r}"
            )
        given = [
            name for name, v in (("gain", self.gain), ("poles", self.poles), ("kalman", self.kalman_q)) if v is not None
        ]
        if len(given) > 1:
            raise SettingsError(f"estimator: expected at most one of gain, poles, kalman_q/kalman_r but found {given}")
        if self.gain is not None:
            _finite_array("gain", self.gain)
        if self.poles is not None:
            object.__setattr__(self, "poles", _stable_poles(self.poles))
        if self.kalman_q is not None:
            _check_covariance("kalman_q", self.kalman_q)
            _check_weight("kalman_r", self.kalman_r, definite=True)

    @property
    def source(self) -> str:
        """Which way of getting the gain wins: ``"gain"``, ``"poles"``, ``"kalman"`` or ``"bandwidth"``."""
        if self.gain is not None:
            return "gain"
        if self.poles is not None:
            return "poles"
        if self.kalman_q is not None:
            return "kalman"
        return "bandwidth"


@dataclass(frozen=True)
class ControllerSettings:
    """Settings shared by the three controllers (offset-free EOMPC, EOMPC, offset-free MPC).

    Bounds may be scalars (the same for every selected channel) or vectors of one value per row of
    ``E`` (inputs) or of ``F`` (outputs / states).
    """

    TOML_TYPES: ClassVar[Mapping[str, object]] = {
        "n_max": int,
        "n_min": int,
        "n_min_moving": int,
        "u_min": ARRAY,
        "u_max": ARRAY,
        "y_min": ARRAY,
        "y_max": ARRAY,
        "r": ARRAY,
        "ru": ARRAY,
        "qy": ARRAY,
        "backend": str,
        "estimator": EstimatorSettings,
        "estimator_moving": EstimatorSettings,
        "bd": ARRAY,
        "cd": ARRAY,
        "E": ARRAY,
        "F": ARRAY,
        "warm_start": bool,
        "friction_coulomb": ARRAY,
        "friction_hold_band": ARRAY,
        "friction_rest_velocity": ARRAY,
        "input_delay": int,
        "adaptation": bool,
    }
    """As :attr:`EstimatorSettings.TOML_TYPES`; ``estimator`` is a sub-table."""

    n_max: int = 80
    """Prediction horizon N_max in samples (Eq. 10c); the horizon of the offset-free MPC."""

    n_min: int = 6
    """Smallest settling horizon N_min of Problem D (Eq. 12c); at least n/m for unconstrained solvability."""

    n_min_moving: int | None = None
    """The shortest settling horizon while a move is active (K* > 0), in place of ``n_min`` (None:
    ``n_min``). With K* < N_min the plan of N = N_min stretches the arrival past the requested time
    each sample; a value down to n/m keeps it (``n_min`` is then the regulation horizon after the
    arrival); raised to n/m where it is below (with ``input_delay`` the model has more states). EOMPC
    kinds only."""

    u_min: Any = -3.0
    """Lower bound of E u_k (A for the paper's motor)."""

    u_max: Any = 3.0
    """Upper bound of E u_k."""

    y_min: Any = -0.25
    """Lower bound of the outputs y_k (or of F x_k when ``F`` is given), k = 1..N_max (m)."""

    y_max: Any = 0.25
    """Upper bound of the outputs y_k (or of F x_k when ``F`` is given)."""

    r: Any = 1.0
    """Energy weight R of Problems C/A: the cost is sum u_k' R u_k (scalar or m x m, positive definite)."""

    ru: Any = 1.0
    """Offset-free MPC input weight R_u of Eq. (6a) on u_k - u_ref (scalar or m x m, positive definite)."""

    qy: Any = 1000.0
    """Offset-free MPC output weight Q_y of Eq. (6a) on y_k - y_ref (scalar or p x p, semi-definite)."""

    backend: str = "fast"
    """QP backend, one of :data:`BACKENDS`."""

    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    """How the estimator gain is obtained."""

    estimator_moving: EstimatorSettings | None = None
    """The estimator while a move is active (K* > 0), in place of ``estimator`` (None: ``estimator``
    throughout): a faster one follows the cogging and the model error along the move, the slower one
    keeps the noise out at rest. Both estimate the same state, which carries over at the switch."""

    bd: Any = None
    """Disturbance input matrix Bd (n x nd); ``None`` = input disturbance Bd = B (ignored by EOMPC)."""

    cd: Any = None
    """Disturbance output matrix Cd (p x nd); ``None`` = zeros (ignored by EOMPC)."""

    E: Any = None
    """Input selection of the bounds u_min <= E u_k <= u_max (q_u x m); ``None`` = identity."""

    F: Any = None
    """State selection of the bounds y_min <= F x_k <= y_max (q_x x n, Eq. 6f/10f); ``None`` = the
    bounds apply to the outputs y_k (Eq. 15e)."""

    warm_start: bool = True
    """OSQP: start each solve from the previous solution (False = cold start from zero every solve)."""

    friction_coulomb: Any = None
    """Coulomb friction level Fc (A, at the input) modelled as a known disturbance by the offset-free
    controllers (:mod:`controller.friction`); ``None`` or 0 = no friction model (the paper's setting).
    From a model file's ``[friction] coulomb_A`` or the scenario; single-input single-output only."""

    friction_hold_band: Any = 1.0e-6
    """With ``friction_coulomb``: |error| (output units) inside which a carriage at rest is held."""

    friction_rest_velocity: Any = 1.0e-3
    """With ``friction_coulomb``: estimated speed (output units/s) below which the carriage is at rest."""

    input_delay: int = 0
    """Samples from a computed input to the plant: 0 when the input computed from y_k acts over
    [t_k, t_k+1] (``cosim run``); 1 for a drive that applies it at t_k+1, or a parallel (Jacobi)
    co-simulation master such as libcosim. The controller then plans with the model's input delayed
    (:func:`controller.model.with_input_delay`: the inputs in flight become states it knows)."""

    adaptation: bool = False
    """Offset-free kinds: fit the plant's gain and damping error while moving and correct the current
    for them (:mod:`controller.adaptation`); single input and output, input disturbance, no delay."""

    def __post_init__(self) -> None:
        for name in ("n_max", "n_min"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise SettingsError(f"{name}: expected a positive integer number of samples but found {v!r}")
        v = self.input_delay
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= MAX_INPUT_DELAY:
            raise SettingsError(f"input_delay: expected 0 to {MAX_INPUT_DELAY} samples but found {v!r}")
        v = self.n_min_moving
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1):
            raise SettingsError(f"n_min_moving: expected a positive integer number of samples but found {v!r}")
        for name in ("n_min", "n_min_moving"):
            v = getattr(self, name)
            if v is not None and v > self.n_max:
                raise SettingsError(f"{name}: expected at most n_max = {self.n_max} but found {v}")
        for lo_name, hi_name in (("u_min", "u_max"), ("y_min", "y_max")):
            _check_bounds(lo_name, getattr(self, lo_name), hi_name, getattr(self, hi_name))
        _check_weight("r", self.r, definite=True)
        _check_weight("ru", self.ru, definite=True)
        _check_weight("qy", self.qy, definite=False)
        if self.backend not in BACKENDS:
            raise SettingsError(f"backend: expected one of {BACKENDS} but found {self.backend!r}")
        if not isinstance(self.estimator, EstimatorSettings):
            raise SettingsError(f"estimator: expected an EstimatorSettings but found {type(self.estimator).__name__}")
        if self.estimator_moving is not None and not isinstance(self.estimator_moving, EstimatorSettings):
            name = type(self.estimator_moving).__name__
            raise SettingsError(f"estimator_moving: expected an EstimatorSettings but found {name}")
        _check_friction(self.friction_coulomb, self.friction_hold_band, self.friction_rest_velocity)
        for name in ("warm_start", "adaptation"):
            if not isinstance(getattr(self, name), bool):
                raise SettingsError(f"{name}: expected true or false but found {getattr(self, name)!r}")
