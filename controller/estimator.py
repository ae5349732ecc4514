"""Luenberger state and disturbance estimator, Eq. (3)-(4), with its gain from pole placement, an
explicit gain (predictor or filter form) or a steady-state Kalman filter.

The estimator runs in filter form: prediction x_k|k-1 = A~ x_k-1|k-1 + B~ u_k-1, correction
x_k|k = x_k|k-1 + L (y_k - C~ x_k|k-1), so its error dynamics are (I - L C~) A~ and those are the
poles reported. A predictor-form gain L_p (poles of A~ - L_p C~, as the paper's L; docs/conventions.md §3)
is converted by L = inv(A~) L_p, which gives the same poles.

Glossary: A~, B~, C~ the augmented model of Eq. (2) (``A``, ``B``, ``C`` here), L the filter-form
gain, Mx = (I - L C~) A~ and Mu = (I - L C~) B~, so that x_k|k = Mx x_k-1|k-1 + Mu u_k-1 + L y_k.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from .errors import EstimatorError
from .model import AugmentedModel
from .settings import EstimatorSettings

__all__ = [
    "PAPER_ESTIMATOR_GAIN",
    "ANGLE_STEP",
    "bandwidth_poles",
    "place_gain",
    "kalman_gain",
    "predictor_to_filter",
    "Estimator",
    "design_estimator",
    "with_known_inputs",
]

PAPER_ESTIMATOR_GAIN = np.array([76.75, 47.40, 541.07])
"""The paper's L for the augmented model Eq. (13), a predictor-form gain (poles of A~ - L C~ at about
13.5 Hz, |z| ~ 0.42)."""
PAPER_ESTIMATOR_GAIN.setflags(write=False)

ANGLE_STEP = np.pi / 12
"""Angle between neighbouring poles of :func:`bandwidth_poles` (15 degrees)."""


def bandwidth_poles(bandwidth_hz: float, n: int, dt: float) -> NDArray[np.complex128]:
    """n distinct discrete poles for an estimator bandwidth: all on |z| = exp(-2 pi f dt), at angles
    (k - (n - 1)/2) * 15 degrees, k = 0..n-1 (conjugate pairs, one real pole when n is odd)."""
    radius = np.exp(-2.0 * np.pi * bandwidth_hz * dt)
    angles = ANGLE_STEP * (np.arange(n) - (n - 1) / 2.0)
    poles: NDArray[np.complex128] = radius * np.exp(1j * angles)
    poles[np.abs(angles) < 1e-15] = radius  # exactly real
    return poles


def _check_poles(name: str, poles: ArrayLike, n: int) -> NDArray[np.complex128]:
    checked = np.asarray(poles, dtype=complex).ravel()
    if checked.size != n:
        raise EstimatorError(f"{name}: expected {n} poles (one per estimated state) but found {checked.size}")
    return checked


def place_gain(
    A: NDArray[np.float64], C: NDArray[np.float64], poles: ArrayLike, form: str = "filter"
) -> NDArray[np.float64]:
    """Gain placing the poles of (I - L C) A (``form="filter"``) or of A - L C (``"predictor"``),
    by ``scipy.signal.place_poles`` on the dual system."""
    n = A.shape[0]
    wanted = _check_poles("poles", poles, n)
    C_out = C @ A if form == "filter" else C
    try:
        res = scipy.signal.place_poles(A.T, C_out.T, wanted)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise EstimatorError(f"pole placement for poles {np.round(wanted, 6).tolist()} failed: {exc}") from exc
    gain: NDArray[np.float64] = res.gain_matrix.T
    return gain


def kalman_gain(A: NDArray[np.float64], C: NDArray[np.float64], Q: ArrayLike, R: ArrayLike) -> NDArray[np.float64]:
    """Steady-state Kalman gain in filter form: P from the DARE (a-priori covariance), L = P C' inv(C P C' + R)."""
    n, p = A.shape[0], C.shape[0]
    Q_arr = np.array(Q, dtype=float)
    if Q_arr.ndim == 0:
        Q_arr = Q_arr * np.eye(n)
    elif Q_arr.ndim == 1:
        if Q_arr.size != n:
            raise EstimatorError(f"kalman_q: expected {n} diagonal entries but found {Q_arr.size}")
        Q_arr = np.diag(Q_arr)
    if Q_arr.shape != (n, n):
        raise EstimatorError(f"kalman_q: expected ({n}, {n}) but found {Q_arr.shape}")
    R_arr = np.array(R, dtype=float)
    R_arr = R_arr * np.eye(p) if R_arr.ndim == 0 else R_arr
    if R_arr.shape != (p, p):
        raise EstimatorError(f"kalman_r: expected ({p}, {p}) but found {R_arr.shape}")
    try:
        P = scipy.linalg.solve_discrete_are(A.T, C.T, Q_arr, R_arr)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise EstimatorError(f"Kalman filter: the Riccati equation has no stabilising solution ({exc})") from exc
    gain: NDArray[np.float64] = P @ C.T @ np.linalg.inv(C @ P @ C.T + R_arr)
    return gain


def predictor_to_filter(A: NDArray[np.float64], L_predictor: NDArray[np.float64]) -> NDArray[np.float64]:
    """L_filter = inv(A) L_predictor (same estimator poles); needs A nonsingular."""
    if abs(np.linalg.det(A)) < 1e-12:
        raise EstimatorError("gain_form 'predictor': expected a nonsingular A~ to convert the gain but A~ is singular")
    return np.asarray(np.linalg.solve(A, L_predictor), dtype=np.float64)


@dataclass(frozen=True, eq=False)
class Estimator:
    """The filter-form Luenberger estimator x_k|k = (I - L C) (A x_k-1|k-1 + B u_k-1) + L y_k."""

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    L: NDArray[np.float64]
    """Filter-form gain (na x p)."""
    poles: NDArray[np.inexact[Any]]
    """Eigenvalues of (I - L C) A, sorted by angle."""
    source: str
    """How the gain was obtained (e.g. ``"gain (predictor form)"``, ``"bandwidth 13.5 Hz"``)."""

    @property
    def Mx(self) -> NDArray[np.float64]:
        """(I - L C) A: x_k|k = Mx x_k-1|k-1 + Mu u_k-1 + L y_k."""
        return np.asarray((np.eye(self.A.shape[0]) - self.L @ self.C) @ self.A, dtype=np.float64)

    @property
    def Mu(self) -> NDArray[np.float64]:
        """(I - L C) B."""
        return np.asarray((np.eye(self.A.shape[0]) - self.L @ self.C) @ self.B, dtype=np.float64)


def _size_of(settings: EstimatorSettings, p: int) -> int | None:
    """The number of states the gain / poles / kalman_q of ``settings`` are sized for."""
    if settings.gain is not None:
        g = np.array(settings.gain, dtype=float)
        return g.shape[0] if g.ndim >= 1 else 1
    if settings.poles is not None:
        return len(settings.poles)
    if settings.kalman_q is not None:
        q = np.array(settings.kalman_q, dtype=float)
        return None if q.ndim == 0 else q.shape[0]
    return None


def design_estimator(aug: AugmentedModel, settings: EstimatorSettings, *, allow_bandwidth_fallback: bool) -> Estimator:
    """The estimator for ``aug`` as ``settings`` says (see :class:`EstimatorSettings` for which source wins).

    With ``allow_bandwidth_fallback`` (EOMPC), a gain, poles or kalman_q sized for a different
    number of states is replaced by pole placement at ``settings.bandwidth_hz``; otherwise it is an
    :class:`EstimatorError`.
    """
    A, B, C = aug.A, aug.B, aug.C
    na, p = A.shape[0], C.shape[0]
    dt = aug.plant.dt
    source = settings.source
    size = _size_of(settings, p)
    note = ""
    if size is not None and size != na:
        if not allow_bandwidth_fallback:
            raise EstimatorError(f"estimator {source}: expected a size for {na} estimated states but found {size}")
        note = f" ({source} sized for {size} states does not fit {na})"
        source = "bandwidth"
    if source == "gain":
        L = np.array(settings.gain, dtype=float).reshape(na, -1) if p == 1 else np.array(settings.gain, dtype=float)
        if L.shape != (na, p):
            raise EstimatorError(f"gain: expected ({na}, {p}) but found {L.shape}")
        if settings.gain_form == "predictor":
            L = predictor_to_filter(A, L)
        label = f"gain ({settings.gain_form} form)"
    elif source == "poles" and settings.poles is not None:
        L = place_gain(A, C, settings.poles, form="filter")
        label = "poles"
    elif source == "kalman":
        L = kalman_gain(A, C, settings.kalman_q, settings.kalman_r)
        label = "kalman"
    else:
        L = place_gain(A, C, bandwidth_poles(settings.bandwidth_hz, na, dt), form="filter")
        label = f"bandwidth {settings.bandwidth_hz:g} Hz{note}"
    M = (np.eye(na) - L @ C) @ A
    eigenvalues = np.linalg.eigvals(M)  # real dtype when every pole is real
    poles = eigenvalues[np.lexsort((eigenvalues.imag, np.angle(eigenvalues)))]
    if np.any(np.abs(poles) >= 1.0):
        raise EstimatorError(
            f"estimator poles: expected inside the unit circle but found {np.round(poles, 6).tolist()}"
        )
    for arr in (L, poles):
        arr.setflags(write=False)
    return Estimator(A=A, B=B, C=C, L=L, poles=poles, source=label)


def with_known_inputs(est: Estimator, aug: AugmentedModel, n: int, in_flight: int) -> Estimator:
    """The estimator ``est`` of a model without input delay, for ``aug``, the same model with
    ``in_flight`` input values in flight as states after its ``n`` plant states
    (:func:`controller.model.with_input_delay`). Those states carry the inputs the controller itself
    applied, so they get no correction (zero rows of the gain); the other rows are ``est``'s. With a
    disturbance on the plant's states the error dynamics would be ``est``'s plus poles at 0; the
    default input disturbance enters through the delay, which moves them (the poles are recomputed and
    reported)."""
    L = np.zeros((aug.A.shape[0], est.L.shape[1]))
    L[:n], L[n + in_flight :] = est.L[:n], est.L[n:]
    M = (np.eye(L.shape[0]) - L @ aug.C) @ aug.A
    eigenvalues = np.linalg.eigvals(M)
    poles = eigenvalues[np.lexsort((eigenvalues.imag, np.angle(eigenvalues)))]
    for arr in (L, poles):
        arr.setflags(write=False)
    source = f"{est.source}, {in_flight} input(s) in flight known"
    return Estimator(A=aug.A, B=aug.B, C=aug.C, L=L, poles=poles, source=source)
