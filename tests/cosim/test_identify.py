"""System identification on the real linear-motor FMU, the fit on analytic data, and model files
(the plants with their friction on: test_identify_friction.py)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

import controller as ctl
from cosim import identify as idm
from cosim.errors import InputError
from cosim.fmu import Mapping

MAPPING = Mapping("u", "position", velocity=None, disturbance=None)
DT = 0.01
# The mass-damper behind the paper's model (docs/conventions.md §2): m = 5 kg, b = 92.5 N s/m, Kf = 20.93 N/A.
MASS, DAMPING, FORCE_CONSTANT = 5.0, 92.5, 20.93
TRUE_POLES = np.array([1.0, math.exp(-DAMPING / MASS * DT)])  # 1 and 0.8311
VELOCITY_GAIN = FORCE_CONSTANT / DAMPING  # 0.2263 m/s per A


@pytest.fixture(scope="module")
def fmu() -> Path:
    import models

    return models.ensure_fmu("linear_motor", 2)


@pytest.fixture(scope="module")
def frictionless(fmu: Path) -> idm.Identification:
    return idm.identify(fmu, MAPPING, order=2, dt=DT, parameters={"friction_model": "off"})


@pytest.fixture(scope="module")
def physical(fmu: Path) -> idm.Identification:
    return idm.identify(fmu, MAPPING, order=2, dt=DT, parameters={"friction_model": "physical"})


def numerator(model: ctl.LTIModel) -> np.ndarray:
    """b1 z^(n-1) + ... + bn of a SISO model with D = 0."""
    return (np.poly(model.A - model.B @ model.C) - np.poly(model.A))[1:]


# -- the built-in linear motor -----------------------------------------------------------------------


def test_frictionless_motor_gives_the_papers_poles_and_velocity_gain(frictionless: idm.Identification) -> None:
    result = frictionless
    assert result.poles.real == pytest.approx(TRUE_POLES, rel=0.01)
    assert np.all(result.poles.imag == 0.0)
    assert result.dc_gain_kind == "velocity"
    assert result.dc_gain == pytest.approx(VELOCITY_GAIN, rel=0.01)
    assert result.dc_gain == pytest.approx(0.2263, rel=0.01)  # the figure docs/conventions.md §2 quotes


def test_frictionless_motor_is_its_exact_zero_order_hold_model(frictionless: idm.Identification) -> None:
    # With friction off the FMU is the exact ZOH solution of the mass-damper (its README): the fit,
    # from closed-loop data with 0.5 um noise, must find that transfer function, not just its poles.
    zoh = ctl.LTIModel.from_continuous(
        [[0.0, 1.0], [0.0, -DAMPING / MASS]], [[0.0], [FORCE_CONSTANT / MASS]], [[1.0, 0.0]], dt=DT
    )
    assert numerator(frictionless.model) == pytest.approx(numerator(zoh), rel=1e-3)  # 0.000197 z + 0.000185
    assert np.poly(frictionless.model.A) == pytest.approx(np.poly(zoh.A), abs=1e-5)


def test_frictionless_fit_on_held_out_data(frictionless: idm.Identification) -> None:
    result = frictionless
    k = result.validation_start
    assert k == pytest.approx(0.7 * len(result.t), abs=1)
    assert result.y_simulated.shape == result.y[k:].shape
    assert result.fit_percent > 95.0
    # the fit as RMS error over the standard deviation of the held-out output
    simulated = ~np.isnan(result.y_simulated)  # the stretches of one-direction motion, from their 2 n-th sample
    assert 0.3 < np.mean(simulated) < 1.0
    held_out = result.y[k:][simulated]
    rms_error = math.sqrt(np.mean((held_out - result.y_simulated[simulated]) ** 2))
    assert result.nrmse == pytest.approx(rms_error / np.std(held_out), rel=1e-9)
    assert result.fit_percent == pytest.approx(100.0 * (1.0 - rms_error / np.std(held_out)), rel=1e-9)


@pytest.mark.parametrize("which", ["frictionless", "physical"])
def test_the_validation_output_is_simulated_not_predicted(which: str, request: pytest.FixtureRequest) -> None:
    """Over each stretch of one-direction motion y_simulated is the model's free run, friction term
    included (u + offset - coulomb sign(v)), from one state: take away the response to those inputs
    from rest and an unforced response C A^j x0 is left, exactly. A one-step predictor, corrected by
    every measurement, would leave the noise in it instead."""
    result: idm.Identification = request.getfixturevalue(which)
    model, k, f = result.model, result.validation_start, result.friction
    simulated = np.flatnonzero(~np.isnan(result.y_simulated))
    ends = np.flatnonzero(np.diff(simulated) > 1)
    first, last = simulated[ends[0] + 1], simulated[ends[1]]  # the second stretch
    y_sim = result.y_simulated[first : last + 1]
    direction = np.sign(result.y[k + last] - result.y[k + first])
    u = result.u[k + first : k + last + 1] + f.offset_A - f.coulomb_A * direction
    _, from_rest, _ = scipy.signal.dlsim((model.A, model.B, model.C, model.D, DT), u, x0=np.zeros(model.n))
    unforced = y_sim - from_rest[:, 0]
    # the unforced response C A^j x0, j = 0, 1, ..., by repeated multiplication
    basis = np.empty((u.size, model.n))
    row = model.C[0]
    for j in range(u.size):
        basis[j] = row
        row = row @ model.A
    x0, *_ = np.linalg.lstsq(basis, unforced, rcond=None)
    assert np.max(np.abs(basis @ x0 - unforced)) < 1e-9 * np.max(np.abs(y_sim))
    noise = result.settings.noise_std
    assert np.max(np.abs(result.y[k + first : k + last + 1] - y_sim)) > 3 * noise  # and it is not the data


def test_the_axis_stays_in_its_band_and_the_record_is_complete(
    frictionless: idm.Identification, physical: idm.Identification
) -> None:
    for result in (frictionless, physical):
        s = result.settings
        n = round(s.duration / DT)
        assert result.t == pytest.approx(np.arange(n) * DT)
        assert result.u.shape == result.y.shape == result.excitation.shape == (n,)
        assert np.max(np.abs(result.y - result.y[0])) < s.band
        assert np.max(result.y - result.y[0]) > 0.8 * s.travel  # and it did move, both ways
        assert np.min(result.y - result.y[0]) < -0.8 * s.travel
        assert set(np.unique(result.excitation)) == {-s.amplitude, s.amplitude}
        # the triangle: +-travel at speed, starting upwards from the start
        assert s.travel - s.speed * DT <= np.max(np.abs(result.reference)) <= s.travel
        assert np.max(np.abs(np.diff(result.reference))) == pytest.approx(s.speed * DT, rel=1e-6)
        assert result.reference[1] > 0.0
        # u is what the plant got: excitation plus the position feedback (kd = 0 by default)
        feedback = s.kp * (result.reference - (result.y - result.y[0]))
        assert result.u == pytest.approx(result.excitation + feedback, abs=1e-4)


def test_frictionless_motor_has_no_friction(frictionless: idm.Identification) -> None:
    assert abs(frictionless.friction.coulomb_A) < 1e-3 and abs(frictionless.friction.offset_A) < 1e-3
    assert frictionless.friction.breakaway_A is None


def test_a_poor_fit_says_what_to_change(physical: idm.Identification) -> None:
    assert physical.fit_percent >= idm.POOR_FIT_PERCENT  # the motor with its friction fits well
    assert idm.poor_fit_warning(physical) is None
    poor = replace(physical, fit_percent=60.04, nrmse=0.3996)
    assert idm.poor_fit_warning(poor) == (
        "the model fits the validation data to 60.0 % only (friction term included): try another --order, a "
        "shorter --clock to excite a resonance, a larger --amplitude against unmodelled forces (cogging), or a "
        "longer --duration"
    )
    reversing = replace(physical, used_fraction=0.12)
    assert idm.poor_fit_warning(reversing) == (
        "only 12 % of the samples moved one way steadily (friction's sign known): the excitation reverses the "
        "axis along the ramps; lower --amplitude, or raise --speed or --kp"
    )


def test_an_experiment_that_never_moves_one_way_is_refused(fmu: Path) -> None:
    settings = idm.IdentifySettings(travel=0.0, amplitude=0.2, clock=0.01, kp=300.0)
    with pytest.raises(idm.IdentifyError, match=r"^not enough one-direction motion: \d+ usable estimation samples"):
        idm.identify(fmu, MAPPING, settings=settings)


def test_integrator_setting_puts_a_pole_at_one(fmu: Path) -> None:
    settings = idm.IdentifySettings(integrator=True, duration=10.0)
    result = idm.identify(fmu, MAPPING, parameters={"friction_model": "off"}, settings=settings)
    assert result.evidence.integrator and result.evidence.decided_by == "override"
    assert result.poles.real[0] == pytest.approx(1.0, abs=1e-12)
    assert result.poles.real == pytest.approx(TRUE_POLES, rel=0.01)
    assert result.dc_gain_kind == "velocity"
    assert result.dc_gain == pytest.approx(VELOCITY_GAIN, rel=0.01)
    assert result.fit_percent > 95.0


def test_no_integrator_setting_leaves_the_poles_free(fmu: Path, frictionless: idm.Identification) -> None:
    result = idm.identify(
        fmu, MAPPING, parameters={"friction_model": "off"}, settings=idm.IdentifySettings(integrator=False)
    )
    assert not result.evidence.integrator and result.evidence.decided_by == "override"
    assert result.dc_gain_kind == "static"
    assert result.poles[0] == frictionless.evidence.free_pole  # the free fit the decision looked at
    assert frictionless.evidence.integrator and frictionless.evidence.decided_by == "data"


def test_same_seed_same_experiment_other_seed_other(fmu: Path, frictionless: idm.Identification) -> None:
    again = idm.identify(fmu, MAPPING, parameters={"friction_model": "off"})
    assert np.array_equal(again.y, frictionless.y)
    other = idm.identify(fmu, MAPPING, parameters={"friction_model": "off"}, settings=idm.IdentifySettings(seed=2))
    assert not np.array_equal(other.excitation, frictionless.excitation)


def test_leaving_the_band_stops_the_experiment(fmu: Path) -> None:
    settings = idm.IdentifySettings(band=0.055)  # the triangle goes to +-0.05 m and the axis overshoots it
    with pytest.raises(
        idm.ExperimentError,
        match=r"^the axis left the position band 0 \+- 0\.055 m at t = \d+\.\d\d s \(position \S+ m\): lower the "
        r"amplitude, the travel or the speed, or raise kp, the stabilising feedback gain$",
    ) as info:
        idm.identify(fmu, MAPPING, parameters={"friction_model": "off"}, settings=settings)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, RuntimeError)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(order=0), r"^order: expected an integer >= 1 but found 0$"),
        (dict(order=2.0), r"^order: expected an integer >= 1 but found 2\.0$"),
        (dict(dt=0.0), r"^dt: expected a positive sample time in s but found 0\.0$"),
        (
            dict(settings=idm.IdentifySettings(duration=0.5)),
            r"^not enough data: 35 estimation and 15 validation samples",
        ),
    ],
)
def test_identify_errors(fmu: Path, kwargs: dict, message: str) -> None:
    with pytest.raises(idm.IdentifyError, match=message):
        idm.identify(fmu, MAPPING, **kwargs)


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(duration=-1.0), r"^settings\.duration: expected a positive number but found -1\.0$"),
        (dict(amplitude=math.nan), r"^settings\.amplitude: expected a finite number but found nan$"),
        (dict(clock=0), r"^settings\.clock: expected a positive number but found 0$"),
        (dict(noise_std=-1e-6), r"^settings\.noise_std: expected a number >= 0"),
        (dict(kp="20"), r"^settings\.kp: expected a finite number but found '20'$"),
        (dict(seed=1.5), r"^settings\.seed: expected an integer >= 0"),
        (dict(validation_fraction=1.0), r"^settings\.validation_fraction: expected a fraction in \(0, 1\)"),
        (
            dict(integrator=1),
            r"^settings\.integrator: expected true, false or none \(decided from the data\) but found 1$",
        ),
        (dict(speed=0.0), r"^settings\.speed: expected a positive number but found 0\.0$"),
        (dict(travel=0.1), r"^settings\.travel: expected a number >= 0 and below the band \(0\.1 m\) but found 0\.1$"),
        (dict(travel=-0.01), r"^settings\.travel: expected a number >= 0"),
    ],
)
def test_settings_are_validated(change: dict, message: str) -> None:
    with pytest.raises(idm.IdentifyError, match=message):
        idm.IdentifySettings(**change)


# -- the fit on analytic data ------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", [False, True])
def test_fit_recovers_a_known_model_from_noise_free_data(integrator: bool) -> None:
    rng = np.random.default_rng(3)
    u = np.repeat(rng.choice([-1.0, 1.0], 100), 5)
    u -= 0.02 * np.cumsum(u) / np.arange(1, u.size + 1)  # keep the integrator's output bounded-ish
    _, y, _ = scipy.signal.dlsim((ctl.PAPER_MODEL.A, ctl.PAPER_MODEL.B, ctl.PAPER_MODEL.C, ctl.PAPER_MODEL.D, DT), u)
    model = idm.fit(u, y[:, 0], order=2, dt=DT, integrator=integrator)
    assert model.dt == DT
    assert np.poly(model.A) == pytest.approx(np.poly(ctl.PAPER_MODEL.A), abs=1e-7)
    assert numerator(model) == pytest.approx([0.0156 * 0.0144, 0.0156 * 0.0101], rel=1e-6)
    # the realisation is the paper's form: companion A, B = [beta, 0]', y = C x, |B| = |C|
    assert model.A[1].tolist() == [1.0, 0.0] and model.B[1, 0] == 0.0
    assert np.linalg.norm(model.B) == pytest.approx(np.linalg.norm(model.C))


def test_fit_errors() -> None:
    with pytest.raises(idm.IdentifyError, match=r"^u, y: expected two 1-D records of one length"):
        idm.fit(np.zeros(100), np.zeros(99), order=2, dt=DT)
    with pytest.raises(idm.IdentifyError, match=r"^not enough data: 40 samples for order 2, expected at least 50$"):
        idm.fit(np.zeros(40), np.zeros(40), order=2, dt=DT)
    with pytest.raises(idm.IdentifyError, match=r"^order: expected an integer >= 1 but found -1$"):
        idm.fit(np.zeros(100), np.zeros(100), order=-1, dt=DT)


# -- model files -------------------------------------------------------------------------------------


def test_model_file_round_trip_is_exact(tmp_path: Path, physical: idm.Identification) -> None:
    path = idm.write_model(tmp_path / "motor.toml", physical)
    model = idm.read_model(path)
    for name in ("A", "B", "C", "D"):
        assert np.array_equal(getattr(model, name), getattr(physical.model, name)), name
    assert model.dt == physical.model.dt
    data = tomllib.loads(path.read_text())
    info = data["identification"]
    assert info["order"] == 2
    assert info["fmu"] == physical.fmu
    assert info["poles_real"] == physical.poles.real.tolist()
    assert info["fit_percent"] == physical.fit_percent
    assert info["dc_gain"] == physical.dc_gain and info["dc_gain_kind"] == physical.dc_gain_kind
    assert info["settings"]["kp"] == physical.settings.kp
    assert (
        info["settings"]["travel"] == physical.settings.travel and info["settings"]["speed"] == physical.settings.speed
    )
    assert "integrator" not in info["settings"]  # None: decided from the data, said in [identification.integrator]
    assert info["integrator"] == {"integrator": True, "decided_by": "data", "reason": physical.evidence.reason()}
    assert info["parameters"] == {"friction_model": "physical"}
    assert "date" in info
    friction = data["friction"]
    assert friction == {
        "coulomb_A": physical.friction.coulomb_A,
        "offset_A": physical.friction.offset_A,
        "breakaway_A": physical.friction.breakaway_A,
    }
    assert idm.read_friction(path) == physical.friction


def test_model_table_has_the_keys_of_a_scenarios_controller_model(tmp_path: Path, physical: idm.Identification) -> None:
    from cosim import scenario

    path = idm.write_model(tmp_path / "m.toml", physical)
    data = tomllib.loads(path.read_text())
    assert set(data["model"]) == {"dt", "A", "B", "C"}  # [friction] is a table of its own, which load_model ignores
    assert set(data["model"]) <= {f.name for f in fields(scenario.ModelSpec)}
    model = scenario.load_model(path)  # what `[controller.model] file = ...` reads
    assert np.array_equal(np.array(model.A), physical.model.A)
    assert np.array_equal(np.array(model.B), physical.model.B)
    assert np.array_equal(np.array(model.C), physical.model.C)
    assert model.dt == physical.model.dt


def test_read_model_reads_the_papers_model(tmp_path: Path) -> None:
    path = tmp_path / "paper.toml"
    path.write_text(
        "[model]\ndt = 0.01\nA = [[1.8311, -0.8311], [1, 0]]\nB = [[0.0156], [0]]\nC = [[0.0144, 0.0101]]\n"
    )
    model = idm.read_model(path)
    assert np.array_equal(model.A, ctl.PAPER_MODEL.A) and np.array_equal(model.B, ctl.PAPER_MODEL.B)
    assert np.array_equal(model.C, ctl.PAPER_MODEL.C) and model.dt == 0.01


GOOD = {"dt": "0.01", "A": "[[1.8311, -0.8311], [1, 0]]", "B": "[[0.0156], [0]]", "C": "[[0.0144, 0.0101]]"}


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(B="[[0.0156, 0]]"), r"/m\.toml: model\.B: expected \(2, 1\) but found \(1, 2\)$"),
        (dict(B="[[0.0156], [0], [0]]"), r"/m\.toml: model\.B: expected \(2, 1\) but found \(3, 1\)$"),
        (dict(C="[[0.0144], [0.0101]]"), r"/m\.toml: model\.C: expected \(1, 2\) but found \(2, 1\)$"),
        (dict(A="[[1, 2, 3], [4, 5, 6]]"), r"/m\.toml: model\.A: expected a square matrix but found shape \(2, 3\)$"),
        (dict(A="[[1, 2], [3]]"), r"/m\.toml: model\.A \(line \d\): expected a matrix \(rows of equal length\), found"),
        (
            dict(A='[["a", 0], [1, 0]]'),
            r"/m\.toml: model\.A\.0\.0 \(line \d\): expected a number, found the string 'a'$",
        ),
        (dict(A="[1, 0]"), r"/m\.toml: model\.A\.0 \(line \d\): expected a list, found int 1$"),
        (dict(C="[[nan, 0.0101]]"), r"/m\.toml: model\.C: expected finite values"),
        (dict(dt="-0.01"), r"/m\.toml: model\.dt \(line \d\): expected a positive sample time, found -0\.01$"),
        (dict(dt='"10 ms"'), r"/m\.toml: model\.dt \(line \d\): expected a number, found the string '10 ms'$"),
        (dict(C=None), r"/m\.toml: model \(line 1\): missing key 'C'$"),
        (dict(D="[[0]]"), r"/m\.toml: model\.D \(line \d\): unknown key 'D'"),
    ],
)
def test_read_model_errors_name_the_key(tmp_path: Path, change: dict, message: str) -> None:
    keys = {**GOOD, **change}
    path = tmp_path / "m.toml"
    path.write_text("[model]\n" + "".join(f"{k} = {v}\n" for k, v in keys.items() if v is not None))
    with pytest.raises(idm.ModelFileError, match=message):
        idm.read_model(path)


@pytest.mark.parametrize(
    "text, message",
    [
        (None, r"^model file '.*nope\.toml' does not exist$"),
        ("[model\n", r"/nope\.toml: malformed TOML: .*\(at line 1, column \d+\)$"),
        ("[controller.model]\ndt = 0.01\n", r"/nope\.toml: missing table \[model\] with dt, A, B, C$"),
    ],
)
def test_read_model_file_errors(tmp_path: Path, text: str | None, message: str) -> None:
    path = tmp_path / "nope.toml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(idm.ModelFileError, match=message) as info:
        idm.read_model(path)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_read_friction_without_the_table_is_none(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_text("[model]\n" + "".join(f"{k} = {v}\n" for k, v in GOOD.items()))
    assert idm.read_friction(path) is None
    path.write_text(path.read_text() + "[friction]\ncoulomb_A = 0.3\n")
    assert idm.read_friction(path) == idm.Friction(coulomb_A=0.3, offset_A=0.0, breakaway_A=None)


@pytest.mark.parametrize(
    "table, message",
    [
        ("offset_A = 0.0", r"/m\.toml: friction: missing key 'coulomb_A'$"),
        ('coulomb_A = "0.3 A"', r"/m\.toml: friction\.coulomb_A: expected a finite number of amperes, found '0\.3 A'$"),
        ("coulomb_A = 0.3\nbreakaway_A = nan", r"/m\.toml: friction\.breakaway_A: expected a finite number of amperes"),
        ("coulomb_A = 0.3\nstatic = 0.4", r"/m\.toml: friction\.static: unknown key, expected coulomb_A, offset_A"),
    ],
)
def test_read_friction_errors_name_the_key(tmp_path: Path, table: str, message: str) -> None:
    path = tmp_path / "m.toml"
    path.write_text("[model]\n" + "".join(f"{k} = {v}\n" for k, v in GOOD.items()) + "[friction]\n" + table + "\n")
    with pytest.raises(idm.ModelFileError, match=message):
        idm.read_friction(path)


def test_a_held_out_record_without_one_direction_motion_is_refused() -> None:
    from cosim.identify_fit import fit_axis

    rng = np.random.default_rng(1)
    u = rng.choice([-1.0, 1.0], 400) + 2.0  # always pushing forwards ...
    _, y, _ = scipy.signal.dlsim((ctl.PAPER_MODEL.A, ctl.PAPER_MODEL.B, ctl.PAPER_MODEL.C, ctl.PAPER_MODEL.D, DT), u)
    y = np.concatenate((y[:, 0], np.full(100, y[-1, 0])))  # ... then standing still for the held-out part
    u = np.concatenate((u, np.zeros(100)))
    with pytest.raises(InputError, match=r"^not enough one-direction motion in the held-out data to check the model"):
        fit_axis(u, y, order=2, dt=DT, n_est=400, min_step=1e-6, still_step=1e-9)
