"""A discrete LTI model of a plant FMU, identified from an experiment on the FMU itself.

The experiment: an integrating axis drifts away under open-loop excitation, so the FMU is excited
around a stabilising feedback, a P(D) loop on the measured position with a small gain, and a PRBS
is added to the current it applies: u = e - kp (y_meas - y_start) - kd (y_meas[k] - y_meas[k-1]) / dt.
The measured position carries seeded white noise, like the real encoder. The experiment stops with an
`ExperimentError` as soon as the axis leaves the position band around its start.

The fit is the plant from the recorded current u to the measured position y (the direct method of
closed-loop identification; never from the excitation or the reference): an ARX(n, n) least-squares
estimate starts an output-error refinement (`scipy.optimize.least_squares` on the simulation error).
The feedback correlates u with the measurement noise, which biases a direct fit; with the excitation
dominating u and micrometre noise on centimetre motion the bias is far below the model's accuracy.
The model is realised in the controllable canonical form of the paper's model (A a companion matrix,
B = [beta, 0, ...]', y = C x), with beta chosen so that |B| = |C|. The fit is reported on the last
part of the record, which the fit did not see: the model is simulated over it from the state
reconstructed from the samples just before it (not one-step-ahead prediction).

The model files it writes and reads are in `cosim.modelfile` (`write_model`, `read_model`, also
importable from here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal

import controller as ctl
from controller.model import observability_matrix
from cosim.errors import FailureError, InputError
from cosim.fmu import Mapping, Plant
from cosim.modelfile import ModelFileError, read_model, write_model

__all__ = [
    "IdentifySettings",
    "Identification",
    "IdentifyError",
    "ExperimentError",
    "ModelFileError",
    "POOR_FIT_PERCENT",
    "identify",
    "poor_fit_warning",
    "fit",
    "write_model",
    "read_model",
]


POOR_FIT_PERCENT = 90.0
"""Below this fit on validation data the model may not serve a controller: `poor_fit_warning` says so.
With their friction on, the flexible axis fits far below it, the linear motor above it."""


class IdentifyError(InputError):
    """An identification that cannot be done as asked: a bad order, setting or too little data."""


class ExperimentError(FailureError):
    """The identification experiment failed on the FMU, e.g. the axis left its position band."""


@dataclass(frozen=True)
class IdentifySettings:
    """The identification experiment and fit. Units are those of the FMU's input and output (A, m)."""

    duration: float = 20.0  # experiment length [s], rounded to whole sample times
    amplitude: float = 1.5  # PRBS excitation added to the current, +-amplitude [A]
    clock: float = 0.1  # PRBS clock period, the shortest time the excitation holds a level [s]
    band: float = 0.1  # half-width of the position band around the start the axis must stay in [m]
    kp: float = 30.0  # stabilising feedback gain on the measured position [A/m]; 0: open loop
    kd: float = 0.0  # derivative gain of that feedback on the measured position [A s/m]
    noise_std: float = 0.5e-6  # measurement noise on the position, like the real encoder [m]
    seed: int = 1  # seed of the excitation and of the measurement noise
    validation_fraction: float = 0.3  # last part of the record held out for validation, in (0, 1)
    integrator: bool = False  # constrain one pole at z = 1 (an integrating axis)

    def __post_init__(self) -> None:
        def fail(name: str, expected: str) -> None:
            raise IdentifyError(f"settings.{name}: expected {expected} but found {getattr(self, name)!r}")

        def number(name: str) -> float:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                fail(name, "a finite number")
            return float(value)

        for name in ("duration", "amplitude", "clock", "band"):
            if not number(name) > 0.0:
                fail(name, "a positive number")
        if number("noise_std") < 0.0:
            fail("noise_std", "a number >= 0")
        number("kp")
        number("kd")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            fail("seed", "an integer >= 0")
        if not 0.0 < number("validation_fraction") < 1.0:
            fail("validation_fraction", "a fraction in (0, 1)")
        if not isinstance(self.integrator, bool):
            fail("integrator", "true or false")


@dataclass(frozen=True, eq=False)
class Identification:
    """An identified model, how well it predicts data it was not fitted to, and the experiment."""

    model: ctl.LTIModel  # x+ = A x + B u, y = C x, sample time model.dt
    poles: np.ndarray  # eigenvalues of model.A (complex), largest magnitude first
    dc_gain: float  # velocity gain [m/s per A] when dc_gain_kind == "velocity", else static gain [m/A]
    dc_gain_kind: str  # "velocity": ((z - 1) G(z) / dt) at z = 1, for an integrating model; "static": G(1)
    nrmse: float  # |y - y_sim| / |y - mean y| on the validation segment (simulated, not predicted)
    fit_percent: float  # 100 (1 - nrmse)
    t: np.ndarray  # experiment sample times [s]
    u: np.ndarray  # current applied at each sample (feedback plus excitation) [A]
    y: np.ndarray  # measured position at each sample (with the measurement noise) [m]
    excitation: np.ndarray  # the PRBS part of u [A]
    validation_start: int  # index of the first validation sample
    y_simulated: np.ndarray  # model output over the validation segment, y[validation_start:] [m]
    fmu: str  # the FMU identified
    order: int  # model order n
    parameters: dict[str, Any] = field(default_factory=dict)  # FMU parameters set for the experiment
    settings: IdentifySettings = field(default_factory=IdentifySettings)

    def to_dict(self) -> dict[str, Any]:
        """Poles (as [real, imaginary] pairs), DC gain and fit, as JSON-ready data."""
        return {
            "poles": [[p.real, p.imag] for p in self.poles],
            "dc_gain": self.dc_gain,
            "dc_gain_kind": self.dc_gain_kind,
            "fit_percent": self.fit_percent,
            "nrmse": self.nrmse,
        }


def identify(
    fmu: Path,
    mapping: Mapping,
    *,
    order: int = 2,
    dt: float = 0.01,
    parameters: dict[str, Any] | None = None,
    settings: IdentifySettings = IdentifySettings(),
) -> Identification:
    """Run the identification experiment on `fmu` and fit a model of `order` with sample time `dt`.

    Example: ``identify(models.ensure_fmu("linear_motor", 2), Mapping("u", "position"),
    parameters={"friction_model": "off"}).poles`` gives about [1, 0.8311].
    """
    if isinstance(order, bool) or not isinstance(order, int) or order < 1:
        raise IdentifyError(f"order: expected an integer >= 1 but found {order!r}")
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0.0:
        raise IdentifyError(f"dt: expected a positive sample time in s but found {dt!r}")
    if not isinstance(settings, IdentifySettings):
        raise IdentifyError(f"settings: expected IdentifySettings but found {type(settings).__name__}")
    n_samples = int(round(settings.duration / dt))
    n_val = int(round(settings.validation_fraction * n_samples))
    n_est = n_samples - n_val
    needed = 10 * (2 * order + 1)  # ten samples per fitted parameter (a, b and the initial state)
    if min(n_est, n_val) < needed:
        raise IdentifyError(
            f"not enough data: {n_est} estimation and {n_val} validation samples for order {order}, "
            f"expected at least {needed} of each (a longer duration or a shorter sample time)"
        )
    parameters = dict(parameters or {})
    t, u, y, e = _experiment(Path(fmu), mapping, dt, n_samples, parameters, settings)

    model = fit(u[:n_est], y[:n_est], order=order, dt=dt, integrator=settings.integrator)
    y_sim = _simulate_from_past(model, u, y, n_est)
    y_val = y[n_est:]
    nrmse = float(np.linalg.norm(y_val - y_sim) / np.linalg.norm(y_val - y_val.mean()))
    poles = np.linalg.eigvals(model.A)
    poles = poles[np.argsort(-np.abs(poles), kind="stable")]
    dc_gain, kind = _dc_gain(model, poles, n_samples)
    for arr in (t, u, y, e, y_sim, poles):
        arr.setflags(write=False)
    return Identification(
        model=model,
        poles=poles,
        dc_gain=dc_gain,
        dc_gain_kind=kind,
        nrmse=nrmse,
        fit_percent=100.0 * (1.0 - nrmse),
        t=t,
        u=u,
        y=y,
        excitation=e,
        validation_start=n_est,
        y_simulated=y_sim,
        fmu=str(fmu),
        order=order,
        parameters=parameters,
        settings=settings,
    )


def poor_fit_warning(identification: Identification) -> str | None:
    """What to try when the model fits the validation data below POOR_FIT_PERCENT; None otherwise."""
    if identification.fit_percent >= POOR_FIT_PERCENT:
        return None
    return (
        f"the model fits the validation data to {identification.fit_percent:.1f} % only: friction or "
        "another nonlinearity biases a linear fit; switch it off for the experiment if the FMU can "
        "(--set NAME=VALUE), or try other --amplitude and --clock"
    )


# -- the experiment ---------------------------------------------------------------------------------


def _prbs(n_samples: int, clock: int, rng: np.random.Generator) -> np.ndarray:
    """A +-1 maximum-length sequence (scipy), each bit held `clock` samples, from a seeded state."""
    bits_needed = -(-n_samples // clock)
    nbits = min(max(int(math.ceil(math.log2(bits_needed + 1))), 4), 32)
    state = rng.integers(0, 2, nbits)
    state[rng.integers(nbits)] = 1  # the all-zero state is the one state that does not run
    seq, _ = scipy.signal.max_len_seq(nbits, state=state, length=bits_needed)
    return np.repeat(2.0 * seq - 1.0, clock)[:n_samples]


def _experiment(
    path: Path, mapping: Mapping, dt: float, n_samples: int, parameters: dict[str, Any], s: IdentifySettings
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Excite the FMU around the feedback loop; the sample times, currents, measurements, excitation."""
    rng = np.random.default_rng(s.seed)
    excitation = s.amplitude * _prbs(n_samples, max(1, round(s.clock / dt)), rng)
    noise = rng.normal(0.0, s.noise_std, n_samples)
    t = np.arange(n_samples) * dt
    u = np.empty(n_samples)
    y = np.empty(n_samples)
    only_position = Mapping(mapping.input, mapping.position, velocity=None, disturbance=None)
    with Plant(path, only_position, parameters, instance_name="identify") as plant:
        start = plant.read().position
        previous = start + noise[0]

        def position_in_band() -> float:
            position = plant.read().position
            if abs(position - start) > s.band:
                raise ExperimentError(
                    f"the axis left the position band {start:g} +- {s.band:g} m at t = {plant.time:.2f} s "
                    f"(position {position:.6g} m): lower the amplitude, or raise kp, the stabilising feedback gain"
                )
            return position

        for k in range(n_samples):
            y[k] = measured = position_in_band() + noise[k]
            u[k] = excitation[k] - s.kp * (measured - start) - s.kd * (measured - previous) / dt
            previous = measured
            plant.set_input(u[k])
            plant.step(dt)
        position_in_band()  # where the last current left the axis
    return t, u, y, excitation


# -- the fit ----------------------------------------------------------------------------------------


def fit(u: np.ndarray, y: np.ndarray, *, order: int, dt: float, integrator: bool = False) -> ctl.LTIModel:
    """The model of `order` from input `u` to output `y` (one value per sample, starting near rest).

    ARX(n, n) least squares (on the differenced output when `integrator` fixes a pole at z = 1), then
    output-error refinement of the polynomials and the initial state on the simulation error.
    """
    if isinstance(order, bool) or not isinstance(order, int) or order < 1:
        raise IdentifyError(f"order: expected an integer >= 1 but found {order!r}")
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.ndim != 1 or u.shape != y.shape:
        raise IdentifyError(f"u, y: expected two 1-D records of one length but found shapes {u.shape} and {y.shape}")
    n = order
    if u.size < 10 * (2 * n + 1):
        raise IdentifyError(f"not enough data: {u.size} samples for order {n}, expected at least {10 * (2 * n + 1)}")
    # Deviations from the start: a constant offset is no state of a stable model. With the pole at 1
    # fixed, the stable rest B / A' is fitted to the differenced output: its simulation error stays
    # bounded where an integrated one would drift with every unmodelled force (friction).
    target = np.diff(y, prepend=y[0]) if integrator else y - y[0]
    n_den = n - 1 if integrator else n  # free denominator coefficients
    a0, b0 = _arx(u, target, n_den, n)

    def residuals(theta: np.ndarray) -> np.ndarray:
        num, den = np.concatenate(([0.0], theta[n_den : n_den + n])), np.concatenate(([1.0], theta[:n_den]))
        # lfilter's state is that of the transposed direct form II, an observable canonical form
        error: np.ndarray = scipy.signal.lfilter(num, den, u, zi=theta[n_den + n :])[0] - target
        return error

    theta0 = np.concatenate((a0, b0, np.zeros(n)))
    theta = scipy.optimize.least_squares(residuals, theta0, x_scale="jac", method="trf").x
    num, den = np.concatenate(([0.0], theta[n_den : n_den + n])), np.concatenate(([1.0], theta[:n_den]))
    if integrator:
        den = np.convolve(den, [1.0, -1.0])
    return _realise(num, den, dt)


def _arx(u: np.ndarray, y: np.ndarray, na: int, nb: int) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares y[k] = -a1 y[k-1] - ... - a_na y[k-na] + b1 u[k-1] + ... + b_nb u[k-nb]."""
    lag = max(na, nb)
    rows = range(lag, len(y))
    phi = np.array([np.concatenate((-y[k - na : k][::-1], u[k - nb : k][::-1])) for k in rows])
    theta, *_ = scipy.linalg.lstsq(phi, y[lag:])
    return theta[:na], theta[na:]


def _realise(num: np.ndarray, den: np.ndarray, dt: float) -> ctl.LTIModel:
    """Controllable canonical form (scipy tf2ss), B = [beta, 0, ...]', C scaled by 1/beta, |B| = |C|."""
    A, B, C, _ = scipy.signal.tf2ss(num[1:], den)  # num[0] = 0: strictly proper
    beta = math.sqrt(float(np.linalg.norm(C))) or 1.0
    return ctl.LTIModel(A=A, B=B * beta, C=C / beta, dt=dt)


def _simulate_from_past(model: ctl.LTIModel, u: np.ndarray, y: np.ndarray, start: int) -> np.ndarray:
    """The model's output from `start` on, from the state reconstructed from the samples before it.

    The state at `start - w` is the least-squares fit of w = 4 n past measurements given the inputs;
    it is then propagated to `start`, and the model is simulated (scipy dlsim) over the rest.
    """
    A, B, C, D = model.A, model.B, model.C, model.D
    w = min(4 * model.n, start)
    k0 = start - w
    system = (A, B, C, D, model.dt)
    forced = scipy.signal.dlsim(system, u[k0:start], x0=np.zeros(model.n))[1][:, 0]
    x, *_ = scipy.linalg.lstsq(_observability(A, C, w), y[k0:start] - forced)
    for k in range(k0, start):
        x = A @ x + B[:, 0] * u[k]
    _, y_sim, _ = scipy.signal.dlsim(system, u[start:], x0=x)
    simulated: np.ndarray = y_sim[:, 0]
    return simulated


def _observability(A: np.ndarray, C: np.ndarray, rows: int) -> np.ndarray:
    """[C; C A; ...; C A^(rows-1)] of a SISO model, also for more rows than states: the controller's
    observability matrix of A padded with states that stay zero (they add exact zeros)."""
    n = A.shape[0]
    size = max(rows, n)
    padded = np.zeros((size, size))
    padded[:n, :n] = A
    return observability_matrix(padded, np.hstack((C, np.zeros((C.shape[0], size - n)))))[:rows, :n]


def _dc_gain(model: ctl.LTIModel, poles: np.ndarray, n_samples: int) -> tuple[float, str]:
    """The static gain G(1), or for a model with a pole at 1 the velocity gain ((z - 1) G(z) / dt)(1).

    A real pole counts as the integrator when its time constant is longer than the experiment
    (|1 - p| < 1 / samples): no experiment of that length tells the two apart.
    """
    # SISO, D = 0: C adj(zI - A) B = det(zI - A + B C) - det(zI - A), without ss2tf's leading ~0 term
    num = np.poly(model.A - model.B @ model.C) - np.poly(model.A)
    den = np.poly(model.A)
    nearest = poles[np.argmin(np.abs(poles - 1.0))]
    if abs(nearest - 1.0) < 1.0 / n_samples:
        rest = np.real(np.poly(np.delete(poles, np.argmin(np.abs(poles - 1.0)))))
        return float(np.polyval(num, 1.0) / np.polyval(rest, 1.0) / model.dt), "velocity"
    return float(np.polyval(num, 1.0) / np.polyval(den, 1.0)), "static"
