"""Identification with the friction on, as a user's own axis FMU has it: the two built-in plants and a
third made by another tool (pythonfmu, with its own names, parameters and Coulomb friction), then
offset-free EOMPC on the identified models. Real FMUs, real experiments, real controllers."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import controller as ctl
from cosim import identify as idm
from cosim import master, scenario
from cosim.fmu import Mapping
from tests.cosim.plants import build_carriage
from tests.cosim.test_flexible import B1, B2, KF, exact_poles

DT = 0.01
# The linear motor (docs/conventions.md §2, models/linear_motor/README.md)
MOTOR = dict(m=5.0, b=92.5, kf=20.93, coulomb=0.30)
# The carriage (tests/cosim/plants/carriage.py): its defaults, friction on
CARRIAGE = dict(m=4.0, b=80.0, kt=18.0, coulomb_force=5.0)
CARRIAGE_VARIABLES = [
    'plant.variables.input="iq"',
    'plant.variables.position="x_carriage"',
    'plant.variables.velocity="v_carriage"',
    'plant.variables.disturbance=""',
]
# offset-free EOMPC tuned for the carriage as the flexible scenario is for its axis: N_min = n/m = 2
CARRIAGE_TUNING = [
    "controller.by_kind.offset-free-eompc.n_min=2",
    "controller.by_kind.offset-free-eompc.estimator.bandwidth_hz=6.0",
]


def rigid_zoh(m: float, b: float, gain: float) -> ctl.LTIModel:
    """The exact zero-order-hold model of a mass-damper driven by gain * current."""
    return ctl.LTIModel.from_continuous([[0.0, 1.0], [0.0, -b / m]], [[0.0], [gain / m]], [[1.0, 0.0]], dt=DT)


def write_lti(path: Path, model: ctl.LTIModel) -> Path:
    path.write_text(f"[model]\ndt = {DT}\nA = {model.A.tolist()}\nB = {model.B.tolist()}\nC = {model.C.tolist()}\n")
    return path


def assert_integrating_poles(found: idm.Identification, others: np.ndarray) -> None:
    """The integrating pole at 1 within 1e-3, every other pole within 1 % (matched by distance)."""
    poles = list(found.poles)
    one = min(poles, key=lambda p: abs(p - 1.0))
    assert abs(one - 1.0) < 1e-3
    poles.remove(one)
    assert found.evidence.integrator and found.evidence.decided_by == "data"
    assert found.dc_gain_kind == "velocity"
    for true in others:
        nearest = min(poles, key=lambda p: abs(p - true))
        assert abs(nearest - true) <= 0.01 * abs(true), (nearest, true)
        poles.remove(nearest)


@pytest.fixture(scope="module")
def carriage_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_carriage(tmp_path_factory.mktemp("carriage"))


@pytest.fixture(scope="module")
def motor() -> idm.Identification:
    import models

    return idm.identify(models.ensure_fmu("linear_motor", 2), Mapping("u", "position", None, None), order=2)


@pytest.fixture(scope="module")
def flexible() -> idm.Identification:
    import models

    fmu = models.ensure_fmu("flexible_axis", 2)
    settings = idm.IdentifySettings(clock=0.02, amplitude=0.75)
    parameters = {"static_current": 0.25}  # as the flexible scenario has it
    return idm.identify(
        fmu, Mapping("motor_current", "load_position", None, None), order=4, parameters=parameters, settings=settings
    )


@pytest.fixture(scope="module")
def carriage(carriage_fmu: Path) -> idm.Identification:
    return idm.identify(carriage_fmu, Mapping("iq", "x_carriage", None, None), order=2)


# -- the identified models and friction --------------------------------------------------------------


def test_the_motor_with_its_stick_slip_friction_and_cogging(motor: idm.Identification) -> None:
    assert_integrating_poles(motor, [math.exp(-MOTOR["b"] / MOTOR["m"] * DT)])  # 0.8311
    assert motor.dc_gain == pytest.approx(MOTOR["kf"] / MOTOR["b"], rel=0.02)  # 0.2263 m/s per A
    assert motor.friction.coulomb_A == pytest.approx(MOTOR["coulomb"], rel=0.10)
    assert motor.fit_percent >= idm.POOR_FIT_PERCENT and idm.poor_fit_warning(motor) is None
    # the axis stayed in its band and moved along the triangle, both ways
    assert np.max(np.abs(motor.y - motor.y[0])) < motor.settings.band
    assert np.max(motor.y - motor.y[0]) > 0.04 and np.min(motor.y - motor.y[0]) < -0.04


def test_the_flexible_axis_with_motor_stick_slip(flexible: idm.Identification) -> None:
    true = exact_poles()  # of the flexible axis with its defaults
    assert_integrating_poles(flexible, [p for p in true if abs(p - 1.0) > 1e-6])
    assert flexible.dc_gain == pytest.approx(KF / (B1 + B2), rel=0.02)  # 0.645 m/s per A
    resonance = [p for p in flexible.poles if p.imag > 0][0]
    true_resonance = [p for p in true if p.imag > 0][0]
    hz = abs(np.log(resonance)) / (2 * np.pi * DT)
    assert hz == pytest.approx(abs(np.log(true_resonance)) / (2 * np.pi * DT), rel=0.02)  # 14.51 Hz
    assert flexible.fit_percent >= 90.0
    assert flexible.friction.coulomb_A == pytest.approx(0.2, rel=0.10)
    assert flexible.friction.breakaway_A is None  # the load moves while the motor sticks: not seen


def test_a_third_axis_made_by_pythonfmu(carriage: idm.Identification) -> None:
    m, b, kt = CARRIAGE["m"], CARRIAGE["b"], CARRIAGE["kt"]
    assert_integrating_poles(carriage, [math.exp(-b / m * DT)])  # 0.8187
    assert carriage.dc_gain == pytest.approx(kt / b, rel=0.02)  # 0.225 m/s per A
    assert carriage.friction.coulomb_A == pytest.approx(CARRIAGE["coulomb_force"] / kt, rel=0.10)  # 0.278 A
    assert carriage.fit_percent >= 90.0


def test_breakaway_is_the_largest_current_held_at_standstill(carriage_fmu: Path) -> None:
    stiction = 6.0  # N: 0.333 A, 20 % above the Coulomb level
    found = idm.identify(carriage_fmu, Mapping("iq", "x_carriage", None, None), parameters={"stiction_force": stiction})
    coulomb = CARRIAGE["coulomb_force"] / CARRIAGE["kt"]
    assert found.friction.coulomb_A == pytest.approx(coulomb, rel=0.10)
    assert found.friction.breakaway_A is not None
    assert coulomb < found.friction.breakaway_A <= stiction / CARRIAGE["kt"] * 1.01


def test_no_integrator_when_the_axis_has_a_spring(carriage_fmu: Path) -> None:
    spring = 300.0  # N/m to ground: poles exp(s dt) of 4 s^2 + 80 s + 300
    found = idm.identify(carriage_fmu, Mapping("iq", "x_carriage", None, None), parameters={"spring": spring})
    true = np.exp(np.roots([CARRIAGE["m"], CARRIAGE["b"], spring]) * DT)
    assert not found.evidence.integrator and found.evidence.decided_by == "data"
    assert found.dc_gain_kind == "static"
    assert found.dc_gain == pytest.approx(CARRIAGE["kt"] / spring, rel=0.02)  # 0.06 m per A
    assert np.sort(found.poles.real) == pytest.approx(np.sort(true.real), rel=0.01)
    assert found.evidence.fit_integrator_percent < found.evidence.fit_free_percent - 5.0
    forced = idm.identify(
        carriage_fmu,
        Mapping("iq", "x_carriage", None, None),
        parameters={"spring": spring},
        settings=idm.IdentifySettings(integrator=True),
    )
    assert forced.evidence.decided_by == "override" and forced.dc_gain_kind == "velocity"
    assert np.min(np.abs(forced.poles - 1.0)) < 1e-12


def test_the_model_file_carries_the_friction(tmp_path: Path, carriage: idm.Identification) -> None:
    path = idm.write_model(tmp_path / "carriage.toml", carriage)
    assert idm.read_friction(path) == carriage.friction
    assert scenario.load_model(path).lti().A.tolist() == carriage.model.A.tolist()  # the scenario's reader


# -- offset-free EOMPC on the identified models, friction on -------------------------------------------


SEEDS = (1, 2, 3)  # noise seeds: the accuracy is the tuning's, not one lucky noise sequence


def assert_accurate(load: Callable[[int], scenario.Scenario]) -> None:
    """At most 1.5 um RMS over the last 0.5 s and 50 um at the requested arrival, for every seed."""
    for seed in SEEDS:
        summary = master.run(load(seed), logs=[]).summary
        assert summary.rms_error_m <= 1.5e-6, (seed, summary.rms_error_m)
        assert abs(summary.moves[0].error_at_arrival_m) <= 50e-6, (seed, summary.moves[0].error_at_arrival_m)


def test_eompc_on_the_identified_motor(tmp_path: Path, motor: idm.Identification) -> None:
    """On the motor's `physical` friction and cogging, with the identified model and its friction level
    (the model file's [friction], which `--model` brings): measured 0.59-0.89 um, 2.4-2.9 um at the arrival."""
    path = idm.write_model(tmp_path / "m.toml", motor)
    assert (
        scenario.load("motor", model_file=path).controller_for().settings.friction_coulomb == motor.friction.coulomb_A
    )
    assert_accurate(lambda seed: scenario.load("motor", [f"noise.seed={seed}"], model_file=path))


def test_eompc_on_the_identified_flexible_axis(tmp_path: Path, flexible: idm.Identification) -> None:
    """Measured 0.60-0.82 um, at most 0.9 um at the arrival."""
    path = idm.write_model(tmp_path / "flexible.toml", flexible)
    assert_accurate(lambda seed: scenario.load("flexible", [f"noise.seed={seed}"], model_file=path))


def test_eompc_on_the_identified_carriage(tmp_path: Path, carriage_fmu: Path, carriage: idm.Identification) -> None:
    """The third-party axis with N_min = n (2) and a 6 Hz estimator: measured 0.54-0.76 um, 0.5 um at
    the arrival; and the same accuracy as with its exact model."""
    sets = CARRIAGE_VARIABLES + CARRIAGE_TUNING
    path = idm.write_model(tmp_path / "carriage.toml", carriage)
    assert_accurate(
        lambda seed: scenario.load("motor", [*sets, f"noise.seed={seed}"], model_file=path, plant_fmu=carriage_fmu)
    )
    identified = master.run(scenario.load("motor", sets, model_file=path, plant_fmu=carriage_fmu), logs=[]).summary
    exact = write_lti(tmp_path / "exact.toml", rigid_zoh(CARRIAGE["m"], CARRIAGE["b"], CARRIAGE["kt"]))
    sets_exact = [*sets, f"controller.friction_coulomb={carriage.friction.coulomb_A}"]  # the same level
    reference = master.run(
        scenario.load("motor", sets_exact, model_file=exact, plant_fmu=carriage_fmu), logs=[]
    ).summary
    assert identified.rms_error_m == pytest.approx(reference.rms_error_m, abs=0.3e-6)


def test_the_controller_takes_the_friction_level_from_the_model_file(
    tmp_path: Path, carriage: idm.Identification
) -> None:
    """A scenario that sets no friction level gets the model file's Coulomb level (what `identify`
    found); a level set with --set, 0 (off) included, wins."""
    path = idm.write_model(tmp_path / "carriage.toml", carriage)
    taken = scenario.load("paper", model_file=path).controller_for("offset-free-eompc").settings
    assert taken.friction_coulomb == carriage.friction.coulomb_A
    off = scenario.load("paper", ["controller.friction_coulomb=0"], model_file=path).controller_for().settings
    assert off.friction_coulomb == 0.0
    # `--model` (load's model_file) brings its plant's level, over the scenario's own (the motor's 0.3 A)
    motor = scenario.load("motor", model_file=path)
    assert motor.controller_for("offset-free-eompc").settings.friction_coulomb == carriage.friction.coulomb_A
    assert scenario.load("motor").controller_for("offset-free-eompc").settings.friction_coulomb == 0.3
