"""The controller object shared by the three kinds, its per-sample result, and ``make_controller``.

One call per sample: ``step(y, reference)`` runs the estimator (Eq. 3-4), the target (Eq. 5), the
horizon search and the QP, and returns a :class:`ControlStep`. Everything works on one sample vector
v = [x~ | u_prev | y | y_ref] (:class:`controller.prediction.Layout`) that the controller keeps and
fills each sample.
"""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .adaptation import Adaptation
from .eompc import EnergyOptimalPlanner
from .errors import ControllerError, SettingsError, ShapeError
from .estimator import Estimator, design_estimator, with_known_inputs
from .friction import FrictionModel
from .landing import Landing
from .model import LTIModel, as_matrix, augment, with_input_delay
from .mpc import OffsetFreeMPCPlanner
from .plan import Planner, PlannerSetup
from .prediction import Bounds, Layout
from .reference import Reference
from .settings import ControllerSettings, EstimatorSettings
from .target import TargetCalculator

__all__ = ["KINDS", "ControlStep", "Controller", "make_controller", "resolve_bounds"]

KINDS = ("offset-free-eompc", "eompc", "offset-free-mpc")
"""``offset-free-eompc``: Problems C and D (Eq. 10-12) with disturbance states; ``eompc``: Problems A
and B (Eq. 7-9), no disturbance model; ``offset-free-mpc``: Eq. (6) over N_max."""


class ControlStep(NamedTuple):
    """What the controller did at one sample (an immutable named tuple: one is made every sample, and
    a frozen dataclass's __init__ cost 1.9 us of a 10 us step, a named tuple's 0.4 us).

    ``status`` is one of: ``"optimal"`` (EOMPC kinds: N = max(K*, N_min) feasible; MPC: QP solved);
    ``"time-optimal"`` (the requested time is too short: the smallest feasible N > max(K*, N_min),
    achieved motion time n * dt); ``"fallback: ..."`` (nothing feasible; see :mod:`controller.eompc`,
    :mod:`controller.fallback` and :mod:`controller.mpc` for the fallback plans, which the text names).
    """

    u: NDArray[np.float64]
    """Input to apply now, u_0 of the plan (m,)."""
    n: int
    """Horizon chosen: the settling horizon N of Problem D (EOMPC kinds), N_max for the MPC."""
    k_star: int
    """Remaining requested motion time K* (samples) of the reference."""
    status: str
    """``"optimal"``, ``"time-optimal"`` or ``"fallback: <reason>, <plan>"``."""
    qps: int
    """Problem C / QP instances solved this sample (a closed-form least-norm solve counts as one)."""
    iterations: int
    """Iterations of the QP solvers this sample (0 when only closed forms were used)."""
    solve_time_s: float
    """Wall time of the whole step (estimator, target, horizon search, QP), in s."""
    x_hat: NDArray[np.float64]
    """State estimate x_k|k (n,)."""
    d_hat: NDArray[np.float64]
    """Disturbance estimate d_k|k (nd,); empty for EOMPC."""
    u_ref: NDArray[np.float64]
    """Steady-state input target of Eq. (5) (m,)."""
    u_plan: NDArray[np.float64]
    """Planned inputs u_0..u_(Nmax-1) (N_max, m)."""
    y_plan: NDArray[np.float64]
    """Predicted outputs y_0..y_Nmax (N_max + 1, p)."""


def _weight(name: str, value: Any, size: int) -> NDArray[np.float64]:
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        return float(arr) * np.eye(size)
    return as_matrix(name, arr, (size, size)).copy()


def _bound_vector(name: str, value: Any, size: int) -> NDArray[np.float64]:
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        return np.full(size, float(arr))
    arr = arr.ravel()
    if arr.size != size:
        raise ShapeError(f"{name}: expected a scalar or {size} values but found {arr.size}")
    return arr


def resolve_bounds(model: LTIModel, s: ControllerSettings) -> Bounds:
    """The bounds of ``s`` against ``model``: E defaults to I, scalars are repeated, sizes checked."""
    m, n, p = model.m, model.n, model.p
    E = np.eye(m) if s.E is None else as_matrix("E", s.E, (None, m))
    e_is_identity = E.shape == (m, m) and np.array_equal(E, np.eye(m))
    F = None if s.F is None else as_matrix("F", s.F, (None, n - s.input_delay * m))
    if F is not None and s.input_delay:  # the bounds are on the plant's states, not the inputs in flight
        F = np.hstack([F, np.zeros((F.shape[0], n - F.shape[1]))])
    qy = p if F is None else F.shape[0]
    return Bounds(
        E=E,
        lo_u=_bound_vector("u_min", s.u_min, E.shape[0]),
        hi_u=_bound_vector("u_max", s.u_max, E.shape[0]),
        F=F,
        lo_y=_bound_vector("y_min", s.y_min, qy),
        hi_y=_bound_vector("y_max", s.y_max, qy),
        e_is_identity=e_is_identity,
    )


class Controller:
    """One of the three controllers of the paper (``kind`` in :data:`KINDS`), built by :func:`make_controller`.

    Attributes: ``kind``, ``dt``, ``n_max``, ``estimator_poles`` (complex, of (I - L C~) A~),
    ``estimator_source`` (how the gain was obtained), ``model``, ``settings``.
    """

    def __init__(self, kind: str, model: LTIModel, settings: ControllerSettings) -> None:
        self.plant_model = model
        model = with_input_delay(model, settings.input_delay)  # the model the controller plans with
        self.kind, self.model, self.settings = kind, model, settings
        self.dt, self.n_max = model.dt, settings.n_max
        offset_free = kind != "eompc"
        in_flight = model.n - self.plant_model.n
        # an explicit bd acts on the plant's states; the default input disturbance enters with the input,
        # through the delay (with a disturbance on the plant's states instead, the default motor hunted
        # at 6 um RMS with the delay; through it, 0.29 um)
        bd = settings.bd
        if bd is not None and in_flight:
            plant_bd = as_matrix("bd", bd, (self.plant_model.n, None))
            bd = np.vstack([plant_bd, np.zeros((in_flight, plant_bd.shape[1]))])
        aug = augment(model, bd, settings.cd, disturbance=offset_free)
        self.aug = aug
        est = self._design(settings.estimator)
        self.estimator = est
        self.estimator_poles = est.poles
        self.estimator_source = est.source
        self.target = TargetCalculator(aug)
        layout = Layout(n=model.n, nd=aug.nd, m=model.m, p=model.p)
        self.layout = layout
        setup = PlannerSetup(
            model=aug,
            target=self.target,
            layout=layout,
            bounds=resolve_bounds(model, settings),
            n_max=settings.n_max,
            backend=settings.backend,
            warm_start=settings.warm_start,
        )
        self.planner: Planner
        if kind == "offset-free-mpc":
            self.planner = OffsetFreeMPCPlanner(
                setup, _weight("ru", settings.ru, model.m), _weight("qy", settings.qy, model.p)
            )
        else:
            self.planner = EnergyOptimalPlanner(
                setup, _weight("r", settings.r, model.m), settings.n_min, settings.n_min_moving
            )
        # the estimator of Eq. (3)-(4) as one map on the sample vector: x~_k|k = estimate @ v
        self._estimate = self._estimate_map(est)
        self._estimate_at_rest = self._estimate
        self.estimator_moving = None if settings.estimator_moving is None else self._design(settings.estimator_moving)
        self._estimate_moving = (
            self._estimate if self.estimator_moving is None else self._estimate_map(self.estimator_moving)
        )
        self._input_target = self.target.Tu_d @ layout.dsel + self.target.Tu_y @ layout.rsel  # u_ref on v
        self._sample = np.zeros(layout.nv)
        self._n_inputs = settings.n_max * model.m
        # what step() reads every sample, looked up once (Layout's slices are computed properties)
        self._slices = (layout.sl_y, layout.sl_r, layout.sl_u)
        self._sizes = (layout.na, model.n, model.m, model.p)
        self._plan_size = setup.plan_size
        self.friction = _friction_model(kind, self.plant_model, model, aug.nd, settings)
        self._in_flight = in_flight
        self.adaptation = _adaptation(self, settings)
        self._k_prev = 0
        self.reset(np.zeros(model.p))

    def _design(self, est_settings: EstimatorSettings) -> Estimator:
        """The estimator of ``est_settings`` for the augmented model (with an input delay: designed
        without it, the inputs in flight known states)."""
        offset_free, in_flight = self.kind != "eompc", self.model.n - self.plant_model.n
        s = self.settings
        if in_flight:
            undelayed = augment(self.plant_model, s.bd, s.cd, disturbance=offset_free)
            est = design_estimator(undelayed, est_settings, allow_bandwidth_fallback=not offset_free)
            return with_known_inputs(est, self.aug, self.plant_model.n, in_flight)
        return design_estimator(self.aug, est_settings, allow_bandwidth_fallback=not offset_free)

    def _estimate_map(self, est: Estimator) -> NDArray[np.float64]:
        layout = self.layout
        estimate = np.zeros((layout.na, layout.nv))
        estimate[:, layout.sl_x] = est.Mx
        estimate[:, layout.sl_u] = est.Mu
        estimate[:, layout.sl_y] = est.L
        return estimate

    def reset(self, y0: ArrayLike) -> None:
        """Estimate at rest at output ``y0``: x^ = x_ref(y0) of Eq. (5) with d^ = 0, previous input
        u_ref(y0) (zero for the integrating plants of the paper)."""
        y0 = np.atleast_1d(np.array(y0, dtype=float)).ravel()
        if y0.size != self.model.p:
            raise ShapeError(f"y0: expected {self.model.p} output values but found {y0.size}")
        x_ref, u_ref = self.target.solve(np.zeros(self.aug.nd), y0)
        sample, layout = self._sample, self.layout
        sample[:] = 0.0
        sample[: self.model.n] = x_ref
        sample[layout.sl_u] = u_ref
        sample[layout.sl_r] = y0
        self.planner.reset()
        if self.friction is not None:
            self.friction.reset()
        if self.adaptation is not None:
            self.adaptation.reset()
        self._k_prev = 0

    def step(self, y: ArrayLike, reference: Reference) -> ControlStep:
        """One sample: measurement ``y`` (p,) and ``reference`` in, the input and diagnostics out."""
        t0 = time.perf_counter()
        sample = self._sample
        sl_y, sl_r, sl_u = self._slices
        na, n, m, p = self._sizes
        sample[sl_y] = y
        sample[sl_r] = reference.y_ref
        friction = self.friction
        if friction is not None:
            if self._in_flight:  # the friction acts on the plant now, not through the delayed input
                sample[n] += friction.known
            else:
                sample[sl_u] += friction.known  # the input the model saw: u_prev plus the known friction
        x_hat = (self._estimate_moving if reference.k_star > 0 else self._estimate_at_rest) @ sample
        if friction is not None and self._in_flight:
            x_hat[n] -= friction.known
        sample[:na] = x_hat
        adaptation = self.adaptation
        if adaptation is not None:
            if reference.k_star > self._k_prev:
                adaptation.restart_filters(float(x_hat[n]))
            elif reference.k_star > 0:
                adaptation.update(float(x_hat[n]))
            elif self._k_prev > 0 and friction is not None:  # arrived: the friction in the model's units
                friction.arrive(adaptation.gain(), x_hat)
                sample[n] = x_hat[n]
            self._k_prev = reference.k_star
        u_hold = None
        if friction is not None:
            y_now = float(sample[na + m])
            held = friction.holding
            known, u_hold = friction.disturbance(x_hat, y_now, float(reference.y_ref[0]), reference.k_star)
            if held and not friction.holding:  # a hold's end may have set the estimate at rest (rest_state)
                sample[:na] = x_hat
            sample[n] += known  # the planner's disturbance: d^ plus the known friction
        vector, horizon, status, qps, iterations = self.planner.plan(sample, reference.k_star)
        u = vector[:m]
        if friction is not None:
            sample[n] = x_hat[n]
            if u_hold is not None:
                u = np.full(1, u_hold)
            friction.last_input = float(u[0])  # a breakaway's current tells the friction level
        sample[sl_u] = u
        if adaptation is not None:
            if u_hold is None and reference.k_star > 0:  # the fit is of the motion: corrected while moving
                w = float(u[0])
                v_hat = adaptation.velocity(x_hat)
                applied = adaptation.correct(w, v_hat)
                adaptation.record(applied, v_hat, w)
                u = np.full(1, applied)
            else:
                adaptation.pause()
                u = np.full(1, adaptation.correct_gain(float(u[0])))  # a current of the plant
        u_ref = self._input_target @ sample
        n_inputs = self._n_inputs
        elapsed = time.perf_counter() - t0
        return ControlStep(
            u=u,
            n=horizon,
            k_star=reference.k_star,
            status=status,
            qps=qps,
            iterations=iterations,
            solve_time_s=elapsed,
            x_hat=x_hat[:n],
            d_hat=x_hat[n:],
            u_ref=u_ref,
            u_plan=vector[:n_inputs].reshape(self.n_max, m),
            y_plan=vector[n_inputs : self._plan_size].reshape(self.n_max + 1, p),
        )


def _friction_model(
    kind: str, plant: LTIModel, model: LTIModel, nd: int, settings: ControllerSettings
) -> FrictionModel | None:
    """The friction model of ``settings.friction_coulomb`` (offset-free kinds, input disturbance, SISO);
    ``model`` is ``plant`` with its inputs in flight (``input_delay``)."""
    if not settings.friction_coulomb or kind == "eompc":
        return None
    if model.m != 1 or model.p != 1 or nd != 1 or settings.bd is not None:
        raise SettingsError(
            "friction_coulomb: expected a single-input single-output model with the input disturbance "
            f"(bd unset) but found m = {model.m}, p = {model.p}, bd = {settings.bd!r}"
        )
    # on x~ = [x; in flight; d]: the estimated output C x (Cd = 0 unless set) and velocity C (A - I) x / dt
    rows = np.zeros((2, model.n + nd))
    rows[0] = augment(model, settings.bd, settings.cd, disturbance=True).C[0]
    rows[1, : plant.n] = (plant.C @ (plant.A - np.eye(plant.n)))[0] / plant.dt
    landing = None
    if settings.friction_landing:
        if model.n != plant.n:
            raise SettingsError(f"friction_landing: expected input_delay = 0 but found {settings.input_delay}")
        try:
            landing = Landing(plant, float(settings.friction_hold_band))
        except ValueError as exc:
            raise SettingsError(str(exc)) from exc
    return FrictionModel(
        float(settings.friction_coulomb),
        float(settings.friction_hold_band),
        float(settings.friction_rest_velocity),
        rows,
        landing,
        bool(settings.friction_rest_decay),
        _rest_state(plant),
    )


def _rest_state(plant: LTIModel) -> NDArray[np.float64] | None:
    """The plant's state at rest at output 1 with no net input, Eq. (5) with d = 0 (None: the plant needs an
    input to rest there, i.e. it does not integrate, and static friction cannot stand for that input)."""
    target = TargetCalculator(augment(plant, disturbance=False))
    x_rest, u_rest = target.Tx_y[:, 0], target.Tu_y[:, 0]
    if np.max(np.abs(plant.B @ u_rest)) > 1e-9 * np.max(np.abs(x_rest)):  # B u_rest = (I - A) x_rest
        return None
    return x_rest.copy()


def _adaptation(ctrl: Controller, settings: ControllerSettings) -> Adaptation | None:
    """The adaptation of ``settings.adaptation`` (offset-free kinds, input disturbance, SISO, no delay)."""
    if not settings.adaptation or ctrl.kind == "eompc":
        return None
    model = ctrl.model
    if model.m != 1 or model.p != 1 or ctrl.aug.nd != 1 or settings.bd is not None or ctrl._in_flight:
        raise SettingsError(
            "adaptation: expected a single-input single-output model with the input disturbance (bd unset) "
            f"and no input_delay but found m = {model.m}, p = {model.p}, bd = {settings.bd!r}, "
            f"input_delay = {settings.input_delay}"
        )
    bounds = resolve_bounds(model, settings)
    if not bounds.e_is_identity:
        raise SettingsError("adaptation: expected bounds on the current itself (E unset)")
    row = np.zeros(model.n + 1)  # the estimated velocity C (A - I) x / dt on x~ = [x; d]
    row[: model.n] = (model.C @ (model.A - np.eye(model.n)))[0] / model.dt
    u_range = (float(bounds.lo_u[0]), float(bounds.hi_u[0]))
    return Adaptation((model.A, model.B, model.C), ctrl._estimate_moving, ctrl.layout.na + model.m, row, u_range)


def make_controller(kind: str, model: LTIModel, settings: ControllerSettings | None = None) -> Controller:
    """Build the controller ``kind`` (one of :data:`KINDS`) for ``model`` with ``settings``.

    >>> from controller import PAPER_MODEL, PAPER_ESTIMATOR_GAIN, ControllerSettings, EstimatorSettings
    >>> ctrl = make_controller("offset-free-eompc", PAPER_MODEL,
    ...                        ControllerSettings(estimator=EstimatorSettings(gain=PAPER_ESTIMATOR_GAIN)))
    """
    if kind not in KINDS:
        raise ControllerError(f"kind: expected one of {', '.join(KINDS)} but found {kind!r}")
    if not isinstance(model, LTIModel):
        raise ControllerError(f"model: expected an LTIModel but found {type(model).__name__}")
    if settings is None:
        settings = ControllerSettings()
    if not isinstance(settings, ControllerSettings):
        raise SettingsError(f"settings: expected a ControllerSettings but found {type(settings).__name__}")
    return Controller(kind, model, settings)
