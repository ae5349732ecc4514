"""The fit of an axis with Coulomb friction: ARX least squares with a friction regressor.

The plant is taken as a linear model driven by the current plus a friction current (docs/conventions.md
§4: u_eff = u + d), with d = offset - coulomb sign(v) while the axis moves:

    A(q) y = B(q) (u + d)

On a stretch where the axis moves one way (sign s over the whole regressor window) B(q) d is the
constant B(1) (offset - coulomb s), so the equation-error (ARX) regression

    y[k] = -a1 y[k-1] - ... - an y[k-n] + b1 u[k-1] + ... + bn u[k-n] + c_s s + c_1

is linear in (a, b, c_s, c_1), and coulomb = -c_s / B(1), offset = c_1 / B(1). Only the samples whose
window (the n sample intervals it depends on, and one either side) moves the same way by more than
`min_step` per sample are used: reversals and standstill, where static friction holds the axis and d
is not the Coulomb level, are left out. With a pole forced at z = 1 (an integrator) the same regression
is made on the differenced output, A(q) = (1 - q^-1) A'(q).

Integrator or not is decided from the data: the fit with free poles gives its slowest pole p and, from
the least-squares covariance, its standard error; the axis integrates when p is within three standard
errors of 1 or its time constant dt / (1 - p) is longer than the estimation record, which then cannot
tell the two apart; or when the fit with the integrator simulates the held-out data about as well
(its error at most INTEGRATOR_NRMSE_RATIO times the free fit's): an unmodelled force (cogging) can
bias the free pole by more than its standard error says. Both fits are reported.

The held-out fit simulates the model, friction term included, over every stretch of one-direction
motion of the validation data, each from the state reconstructed from its first 2 n samples (not
one-step-ahead prediction), and is 100 (1 - |y - y_sim| / |y - mean y|) over the simulated samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

import controller as ctl
from cosim.errors import InputError

INTEGRATOR_NRMSE_RATIO = 1.1
"""The integrator is kept when its held-out error is at most this many times that of the free fit."""

__all__ = [
    "INTEGRATOR_NRMSE_RATIO",
    "AxisFit",
    "Friction",
    "IntegratorEvidence",
    "fit_axis",
    "moving_mask",
    "realise",
    "held_out_fit",
]


@dataclass(frozen=True)
class Friction:
    """The friction the fit found, as currents at the input (docs/conventions.md §4: u_eff = u + d,
    d = offset_A - coulomb_A sign(v) while moving)."""

    coulomb_A: float  # Coulomb level [A], >= 0 for friction that opposes the motion
    offset_A: float  # constant disturbance current (a load, asymmetric friction) [A]
    breakaway_A: float | None  # the largest current the axis held at standstill [A]; None: not seen


@dataclass(frozen=True)
class IntegratorEvidence:
    """Why the model has, or has not, a pole at z = 1."""

    free_pole: float  # the free fit's real pole nearest 1
    free_pole_std: float  # its standard error (least-squares covariance)
    time_constant_s: float  # dt / (1 - free_pole); inf at or above 1
    record_s: float  # length of the estimation record [s]
    fit_free_percent: float  # held-out fit with free poles
    fit_integrator_percent: float  # held-out fit with a pole at 1
    integrator: bool  # what the model has
    decided_by: str  # "data" or "override"

    def reason(self) -> str:
        """One line: the free pole, the test and the decision."""
        test = (
            f"free pole {self.free_pole:.6f} +- {self.free_pole_std:.1g} (time constant "
            f"{self.time_constant_s:.3g} s, record {self.record_s:.3g} s); held-out fit "
            f"{self.fit_free_percent:.2f} % free, {self.fit_integrator_percent:.2f} % with an integrator"
        )
        verdict = "integrator" if self.integrator else "no integrator"
        return f"{verdict} ({'--integrator override' if self.decided_by == 'override' else 'from the data'}): {test}"


@dataclass(frozen=True, eq=False)
class AxisFit:
    model: ctl.LTIModel
    friction: Friction
    evidence: IntegratorEvidence
    used: np.ndarray  # the estimation samples the regression used (boolean, over the estimation record)


def moving_mask(y: np.ndarray, order: int, min_step: float) -> tuple[np.ndarray, np.ndarray]:
    """(ok, sign): ok[k] when the intervals k-n-1 .. k all move one way by more than min_step, and
    sign[k] that direction (+1, -1; 0 where not ok)."""
    dy = np.diff(y)
    step = np.sign(dy) * (np.abs(dy) > min_step)
    width = order + 2  # intervals k-n-1 .. k
    n = y.size
    ok = np.zeros(n, dtype=bool)
    sign = np.zeros(n)
    if n - 1 < width:
        return ok, sign
    window = np.lib.stride_tricks.sliding_window_view(step, width)  # row j: intervals j .. j + width - 1
    same = (np.all(window == 1.0, axis=1) | np.all(window == -1.0, axis=1)) & (window[:, 0] != 0.0)
    k = np.arange(window.shape[0]) + order + 1  # row j ends at interval j + n + 1 = k
    ok[k] = same
    sign[k[same]] = window[same, 0]
    return ok, sign


def _regression(
    u: np.ndarray, y: np.ndarray, rows: np.ndarray, sign: np.ndarray, order: int, integrator: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float]:
    """(den, b, cov_a, theta_std_basis, coulomb, offset) of the ARX fit with the friction regressor."""
    target = np.diff(y, prepend=y[0]) if integrator else y - y[0]
    na = order - 1 if integrator else order
    lags_y = rows[:, None] - np.arange(1, na + 1)[None, :]
    lags_u = rows[:, None] - np.arange(1, order + 1)[None, :]
    phi = np.hstack((-target[lags_y], u[lags_u], sign[rows, None], np.ones((rows.size, 1))))
    theta, *_ = scipy.linalg.lstsq(phi, target[rows])
    residual = target[rows] - phi @ theta
    dof = max(rows.size - theta.size, 1)
    cov = float(residual @ residual) / dof * np.linalg.pinv(phi.T @ phi)
    a, b = theta[:na], theta[na : na + order]
    den = np.concatenate(([1.0], a))
    if integrator:
        den = np.convolve(den, [1.0, -1.0])
    gain = float(np.sum(b)) or 1e-300
    return den, b, cov[:na, :na], a, -float(theta[na + order]) / gain, float(theta[-1]) / gain


def _pole_nearest_one(den: np.ndarray, cov_a: np.ndarray) -> tuple[float, float]:
    """The real root of den nearest 1 (or the real part of the nearest root) and its standard error."""
    roots = np.roots(den)
    p = roots[np.argmin(np.abs(roots - 1.0))]
    n = den.size - 1
    slope = np.polyval(np.polyder(den), p)
    grad = -np.array([p ** (n - i) for i in range(1, n + 1)]) / slope  # dp / da_i
    var = float(np.real(np.conj(grad) @ cov_a @ grad)) if cov_a.shape[0] == n else 0.0
    return float(p.real), math.sqrt(max(var, 0.0))


def realise(b: np.ndarray, den: np.ndarray, dt: float) -> ctl.LTIModel:
    """Controllable canonical form (scipy tf2ss), B = [beta, 0, ...]', C scaled by 1/beta, |B| = |C|."""
    A, B, C, _ = scipy.signal.tf2ss(b, den)
    beta = math.sqrt(float(np.linalg.norm(C))) or 1.0
    return ctl.LTIModel(A=A, B=B * beta, C=C / beta, dt=dt)


def held_out_fit(
    model: ctl.LTIModel, friction: Friction, u: np.ndarray, y: np.ndarray, ok: np.ndarray, sign: np.ndarray
) -> tuple[float, np.ndarray]:
    """(nrmse, y_sim): the model with its friction simulated over each stretch of one-direction motion
    (runs of `ok`), each from the state fitted to its first 2 n samples; y_sim is NaN elsewhere."""
    n, w = model.n, 2 * model.n
    y_sim = np.full(y.size, np.nan)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], ok.astype(np.int8), [0]))))
    system = (model.A, model.B, model.C, model.D, model.dt)
    for k0, k1 in zip(edges[::2], edges[1::2], strict=True):
        a = k0 - n  # the samples a .. k1 - 1 lie on the stretch (ok[k0] covers intervals k0 - n - 1 on)
        if k1 - a < w + 2:
            continue
        d = friction.offset_A - friction.coulomb_A * sign[k0]
        inputs = u[a:k1] + d
        forced = scipy.signal.dlsim(system, inputs, x0=np.zeros(n))[1][:, 0]
        x0, *_ = scipy.linalg.lstsq(_observability(model.A, model.C, w), y[a : a + w] - forced[:w])
        free = scipy.signal.dlsim(system, inputs, x0=x0)[1][:, 0]
        y_sim[a + w : k1] = free[w:]
    evaluated = ~np.isnan(y_sim)
    if np.count_nonzero(evaluated) < 2:
        return math.inf, y_sim
    measured = y[evaluated]
    nrmse = float(np.linalg.norm(measured - y_sim[evaluated]) / np.linalg.norm(measured - measured.mean()))
    return nrmse, y_sim


def _observability(A: np.ndarray, C: np.ndarray, rows: int) -> np.ndarray:
    """[C; C A; ...; C A^(rows-1)] of a SISO model."""
    out = np.empty((rows, A.shape[0]))
    row = C[0]
    for i in range(rows):
        out[i] = row
        row = row @ A
    return out


def breakaway(u: np.ndarray, y: np.ndarray, still_step: float, offset: float) -> float | None:
    """The largest |u - offset| held over a standstill (3 or more sample intervals with |dy| <=
    still_step), over at least 3 such standstills; None when fewer were seen."""
    still = np.concatenate(([0], (np.abs(np.diff(y)) <= still_step).astype(np.int8), [0]))
    edges = np.flatnonzero(np.diff(still))
    held = [
        float(np.max(np.abs(u[k0:k1] - offset))) for k0, k1 in zip(edges[::2], edges[1::2], strict=True) if k1 - k0 >= 3
    ]
    return max(held) if len(held) >= 3 else None


def _seen_breakaway(held: float | None, coulomb: float) -> float | None:
    """The breakaway level seen: None when the standstills all ended below the Coulomb level (by the
    excitation, not by a force that broke the axis away)."""
    return held if held is not None and held >= coulomb else None


def fit_axis(
    u: np.ndarray,
    y: np.ndarray,
    *,
    order: int,
    dt: float,
    n_est: int,
    min_step: float,
    still_step: float,
    integrator: bool | None = None,
) -> tuple[AxisFit, float, np.ndarray]:
    """The model and friction from the first n_est samples, checked on the rest; (fit, nrmse, y_sim)."""
    ok, sign = moving_mask(y, order, min_step)
    est, val = ok.copy(), ok.copy()
    est[n_est:] = False
    val[: n_est + order + 2] = False  # no validation window reaches into the estimation record
    rows = np.flatnonzero(est)
    if rows.size < 10 * (2 * order + 3):
        raise InputError(
            f"not enough one-direction motion: {rows.size} usable estimation samples for order {order}, expected "
            f"at least {10 * (2 * order + 3)} (raise the speed or kp, lower the amplitude, or a longer duration)"
        )
    candidates: dict[bool, tuple[ctl.LTIModel, Friction, float, np.ndarray]] = {}
    pole = std = math.nan
    for forced in (False, True):
        den, b, cov_a, _, coulomb, offset = _regression(u, y, rows, sign, order, forced)
        if not forced:
            pole, std = _pole_nearest_one(den, cov_a)
        # the current alone holds an integrating axis at standstill; against a spring it does not
        held = _seen_breakaway(breakaway(u, y, still_step, offset), coulomb) if forced else None
        friction = Friction(coulomb_A=coulomb, offset_A=offset, breakaway_A=held)
        model = realise(b, den, dt)
        nrmse, y_sim = held_out_fit(model, friction, u, y, val, sign)
        candidates[forced] = (model, friction, nrmse, y_sim)
    record = n_est * dt
    tau = dt / (1.0 - pole) if pole < 1.0 else math.inf
    fits_as_well = candidates[True][2] <= INTEGRATOR_NRMSE_RATIO * candidates[False][2]
    from_data = abs(1.0 - pole) <= max(3.0 * std, dt / record) or fits_as_well
    chosen = from_data if integrator is None else integrator
    model, friction, nrmse, y_sim = candidates[chosen]
    if not math.isfinite(nrmse):
        raise InputError(
            "not enough one-direction motion in the held-out data to check the model on (raise the speed or kp, "
            "lower the amplitude, or a longer duration)"
        )
    evidence = IntegratorEvidence(
        free_pole=pole,
        free_pole_std=std,
        time_constant_s=tau,
        record_s=record,
        fit_free_percent=100.0 * (1.0 - candidates[False][2]),
        fit_integrator_percent=100.0 * (1.0 - candidates[True][2]),
        integrator=chosen,
        decided_by="data" if integrator is None else "override",
    )
    return AxisFit(model=model, friction=friction, evidence=evidence, used=est[:n_est]), nrmse, y_sim
