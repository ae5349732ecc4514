"""A discrete LTI model of an axis FMU and its friction, identified from an experiment on the FMU itself.

The experiment (`cosim.identify_experiment`): a P(D) loop on the measured position makes the axis follow
a slow triangular reference inside its position band, and a PRBS is added to the current; the axis
keeps moving one way along each ramp, so its friction keeps a known sign while the excitation varies
its velocity. The fit (`cosim.identify_fit`): ARX least squares from the recorded current to the
measured position (the direct method of closed-loop identification) with a Coulomb-friction
regressor, on the samples of one-direction motion only; integrator or not decided from the data;
the model with its friction checked on the last part of the record, which the fit did not see.

The model is realised in the controllable canonical form of the paper's model (A a companion matrix,
B = [beta, 0, ...]', y = C x), with beta chosen so that |B| = |C|. The model files it writes and reads
are in `cosim.modelfile` (`write_model`, `read_model`, `read_friction`, also importable from here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import controller as ctl
from cosim.errors import InputError
from cosim.fmu import Mapping
from cosim.identify_experiment import ExperimentError, Record, run_experiment
from cosim.identify_fit import Friction, IntegratorEvidence, fit_axis, realise
from cosim.modelfile import ModelFileError, read_friction, read_model, write_model

__all__ = [
    "IdentifySettings",
    "Identification",
    "IdentifyError",
    "ExperimentError",
    "ModelFileError",
    "Friction",
    "IntegratorEvidence",
    "POOR_FIT_PERCENT",
    "identify",
    "poor_fit_warning",
    "fit",
    "write_model",
    "read_model",
    "read_friction",
]


POOR_FIT_PERCENT = 90.0
"""Below this fit on validation data the model may not serve a controller: `poor_fit_warning` says so."""
MIN_USED_FRACTION = 0.2
"""Below this fraction of estimation samples in one-direction motion the experiment hardly moved the
axis steadily: `poor_fit_warning` says what to change."""


MOVING_SPEED = 0.25
"""A sample interval counts as motion in one direction when the axis moved at least this fraction of the
reference's speed: slower, a flexible axis's motor (where the friction acts) may move the other way
than the measured load."""


class IdentifyError(InputError):
    """An identification that cannot be done as asked: a bad order, setting or too little data."""


@dataclass(frozen=True)
class IdentifySettings:
    """The identification experiment and fit. Units are those of the FMU's input and output (A, m)."""

    duration: float = 20.0  # experiment length [s], rounded to whole sample times
    amplitude: float = 1.5  # PRBS excitation added to the current, +-amplitude [A]
    clock: float = 0.1  # PRBS clock period, the shortest time the excitation holds a level [s]
    band: float = 0.1  # half-width of the position band around the start the axis must stay in [m]
    travel: float = 0.05  # the triangular reference goes to start +- travel [m]; 0: no reference
    speed: float = 0.4  # speed of the triangular reference [m/s]
    kp: float = 30.0  # stabilising feedback gain on the measured position [A/m]; 0: open loop
    kd: float = 0.0  # derivative gain of that feedback on the measured position [A s/m]
    noise_std: float = 0.5e-6  # measurement noise on the position, like the real encoder [m]
    seed: int = 1  # seed of the excitation and of the measurement noise
    validation_fraction: float = 0.3  # last part of the record held out for validation, in (0, 1)
    integrator: bool | None = None  # None: decided from the data; True / False: forced

    def __post_init__(self) -> None:
        def fail(name: str, expected: str) -> None:
            raise IdentifyError(f"settings.{name}: expected {expected} but found {getattr(self, name)!r}")

        def number(name: str) -> float:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                fail(name, "a finite number")
            return float(value)

        for name in ("duration", "amplitude", "clock", "band", "speed"):
            if not number(name) > 0.0:
                fail(name, "a positive number")
        if not 0.0 <= number("travel") < self.band:
            fail("travel", f"a number >= 0 and below the band ({self.band:g} m)")
        if number("noise_std") < 0.0:
            fail("noise_std", "a number >= 0")
        number("kp")
        number("kd")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            fail("seed", "an integer >= 0")
        if not 0.0 < number("validation_fraction") < 1.0:
            fail("validation_fraction", "a fraction in (0, 1)")
        if self.integrator is not None and not isinstance(self.integrator, bool):
            fail("integrator", "true, false or none (decided from the data)")


@dataclass(frozen=True, eq=False)
class Identification:
    """An identified model and friction, how well they predict data they were not fitted to, and the
    experiment."""

    model: ctl.LTIModel  # x+ = A x + B u_eff, y = C x, sample time model.dt (u_eff = u + d)
    friction: Friction  # the friction current d while moving: offset_A - coulomb_A sign(v)
    evidence: IntegratorEvidence  # integrator or not, and why
    poles: np.ndarray  # eigenvalues of model.A (complex), largest magnitude first
    dc_gain: float  # velocity gain [m/s per A] when dc_gain_kind == "velocity", else static gain [m/A]
    dc_gain_kind: str  # "velocity": ((z - 1) G(z) / dt) at z = 1, for an integrating model; "static": G(1)
    nrmse: float  # |y - y_sim| / |y - mean y| over the simulated validation samples
    fit_percent: float  # 100 (1 - nrmse)
    used_fraction: float  # of the estimation samples, those of one-direction motion that the fit used
    record: Record  # what the experiment recorded, one value per sample (t, u, y, excitation, reference)
    validation_start: int  # index of the first validation sample
    y_simulated: np.ndarray  # model output over y[validation_start:]; NaN where not simulated [m]
    fmu: str  # the FMU identified
    order: int  # model order n
    parameters: dict[str, Any] = field(default_factory=dict)  # FMU parameters set for the experiment
    settings: IdentifySettings = field(default_factory=IdentifySettings)

    @property
    def t(self) -> np.ndarray:
        """Experiment sample times [s]."""
        return self.record.t

    @property
    def u(self) -> np.ndarray:
        """Current applied at each sample (feedback plus excitation) [A]."""
        return self.record.u

    @property
    def y(self) -> np.ndarray:
        """Measured position at each sample (with the measurement noise) [m]."""
        return self.record.y

    @property
    def excitation(self) -> np.ndarray:
        """The PRBS part of u [A]."""
        return self.record.excitation

    @property
    def reference(self) -> np.ndarray:
        """The triangular position reference, relative to the start [m]."""
        return self.record.reference

    def to_dict(self) -> dict[str, Any]:
        """Poles (as [real, imaginary] pairs), DC gain, friction, integrator evidence and fit, as JSON-ready data."""
        e, f = self.evidence, self.friction
        return {
            "poles": [[p.real, p.imag] for p in self.poles],
            "dc_gain": self.dc_gain,
            "dc_gain_kind": self.dc_gain_kind,
            "fit_percent": self.fit_percent,
            "nrmse": self.nrmse,
            "used_fraction": self.used_fraction,
            "max_excursion_m": float(np.max(np.abs(self.y - self.y[0]))),
            "peak_current_A": float(np.max(np.abs(self.u))),
            "friction": {"coulomb_A": f.coulomb_A, "breakaway_A": f.breakaway_A, "offset_A": f.offset_A},
            "integrator": {
                "integrator": e.integrator,
                "decided_by": e.decided_by,
                "free_pole": e.free_pole,
                "free_pole_std": e.free_pole_std,
                "time_constant_s": e.time_constant_s if math.isfinite(e.time_constant_s) else None,
                "fit_free_percent": e.fit_free_percent,
                "fit_integrator_percent": e.fit_integrator_percent,
            },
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

    Example: ``identify(models.ensure_fmu("linear_motor", 2), Mapping("u", "position")).poles`` gives
    about [1, 0.8311], and ``.friction.coulomb_A`` about 0.30 A, with the motor's friction on.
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
    needed = 10 * (2 * order + 3)  # ten samples per fitted parameter (a, b, friction, offset, initial state)
    if min(n_est, n_val) < needed:
        raise IdentifyError(
            f"not enough data: {n_est} estimation and {n_val} validation samples for order {order}, "
            f"expected at least {needed} of each (a longer duration or a shorter sample time)"
        )
    parameters = dict(parameters or {})
    record = run_experiment(Path(fmu), mapping, dt, n_samples, parameters, settings)
    min_step = max(MOVING_SPEED * settings.speed * dt if settings.travel > 0.0 else 0.0, 10.0 * settings.noise_std)
    try:
        found, nrmse, y_sim = fit_axis(
            record.u,
            record.y,
            order=order,
            dt=dt,
            n_est=n_est,
            min_step=min_step,
            still_step=max(6.0 * settings.noise_std, 1e-12),
            integrator=settings.integrator,
        )
    except InputError as exc:
        raise IdentifyError(str(exc)) from None
    poles = np.linalg.eigvals(found.model.A)
    poles = poles[np.argsort(-np.abs(poles), kind="stable")]
    dc_gain, kind = _dc_gain(found.model, found.evidence.integrator)
    y_val = y_sim[n_est:]
    for arr in (poles, y_val):
        arr.setflags(write=False)
    return Identification(
        model=found.model,
        friction=found.friction,
        evidence=found.evidence,
        poles=poles,
        dc_gain=dc_gain,
        dc_gain_kind=kind,
        nrmse=nrmse,
        fit_percent=100.0 * (1.0 - nrmse),
        used_fraction=float(np.mean(found.used)),
        record=record,
        validation_start=n_est,
        y_simulated=y_val,
        fmu=str(fmu),
        order=order,
        parameters=parameters,
        settings=settings,
    )


def poor_fit_warning(identification: Identification) -> str | None:
    """What to change when the model fits the validation data below POOR_FIT_PERCENT, or when too few
    samples moved one way steadily; None otherwise."""
    r = identification
    if r.used_fraction < MIN_USED_FRACTION:
        return (
            f"only {100 * r.used_fraction:.0f} % of the samples moved one way steadily (friction's sign known): "
            "the excitation reverses the axis along the ramps; lower --amplitude, or raise --speed or --kp"
        )
    if r.fit_percent >= POOR_FIT_PERCENT:
        return None
    return (
        f"the model fits the validation data to {r.fit_percent:.1f} % only (friction term included): try another "
        "--order, a shorter --clock to excite a resonance, a larger --amplitude against unmodelled forces "
        "(cogging), or a longer --duration"
    )


def fit(u: np.ndarray, y: np.ndarray, *, order: int, dt: float, integrator: bool = False) -> ctl.LTIModel:
    """The linear model of `order` from input `u` to output `y` of a plant without friction: ARX(n, n)
    least squares on all samples (on the differenced output when `integrator` fixes a pole at z = 1)."""
    if isinstance(order, bool) or not isinstance(order, int) or order < 1:
        raise IdentifyError(f"order: expected an integer >= 1 but found {order!r}")
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.ndim != 1 or u.shape != y.shape:
        raise IdentifyError(f"u, y: expected two 1-D records of one length but found shapes {u.shape} and {y.shape}")
    n = order
    if u.size < 10 * (2 * n + 1):
        raise IdentifyError(f"not enough data: {u.size} samples for order {n}, expected at least {10 * (2 * n + 1)}")
    target = np.diff(y, prepend=y[0]) if integrator else y - y[0]
    na = n - 1 if integrator else n
    rows = np.arange(n, u.size)
    phi = np.hstack((-target[rows[:, None] - np.arange(1, na + 1)], u[rows[:, None] - np.arange(1, n + 1)]))
    theta = np.linalg.lstsq(phi, target[rows], rcond=None)[0]
    den = np.concatenate(([1.0], theta[:na]))
    if integrator:
        den = np.convolve(den, [1.0, -1.0])
    return realise(theta[na:], den, dt)


def _dc_gain(model: ctl.LTIModel, integrator: bool) -> tuple[float, str]:
    """The static gain G(1), or for a model with a pole at 1 the velocity gain ((z - 1) G(z) / dt)(1)."""
    # SISO, D = 0: C adj(zI - A) B = det(zI - A + B C) - det(zI - A), without ss2tf's leading ~0 term
    num = np.poly(model.A - model.B @ model.C) - np.poly(model.A)
    den = np.poly(model.A)
    if integrator:
        rest, _ = np.polydiv(den, [1.0, -1.0])
        return float(np.polyval(num, 1.0) / np.polyval(rest, 1.0) / model.dt), "velocity"
    return float(np.polyval(num, 1.0) / np.polyval(den, 1.0)), "static"
