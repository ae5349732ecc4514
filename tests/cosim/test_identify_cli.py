"""`cosim identify` on the real FMUs, friction on and off: its options, its report, its warnings and
its errors, and the model file it writes run by `cosim run`."""

import json
import re
import tomllib

import pytest

from tests.cosim.test_cli import invoke, runner  # noqa: F401  (runner: a fixture)


def identify_motor(runner, out, *options, friction="off"):  # noqa: F811
    """`cosim identify` on the built-in linear motor, the model written to `out`."""
    import models

    fmu = str(models.ensure_fmu("linear_motor", 2))
    args = ["--input", "u", "--output", "position", "--set", f"friction_model={friction}", "-o", str(out)]
    return invoke(runner, "identify", fmu, *args, *options)


def test_identify_takes_the_experiment_settings_its_errors_name(runner, tmp_path):  # noqa: F811
    result = identify_motor(runner, tmp_path / "m.toml", "--duration", "5", "--amplitude", "3", "--kp", "0.1")
    assert result.exit_code == 1
    assert re.fullmatch(
        r"Error: the axis left the position band 0 \+- 0\.1 m at t = \d+\.\d\d s \(position \S+ m\): "
        r"lower the amplitude, the travel or the speed, or raise kp, the stabilising feedback gain\n",
        result.stderr,
    )
    result = identify_motor(runner, tmp_path / "m.toml", "--duration", "5", "--kp", "100", "--json")
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["fit_percent"] > 95
    options = ["--travel", "0.03", "--speed", "0.2", "--band", "0.08", "--clock", "0.05", "--duration", "10"]
    result = identify_motor(runner, tmp_path / "s.toml", *options, "--json")
    assert result.exit_code == 0, result.stderr
    settings = tomllib.loads((tmp_path / "s.toml").read_text())["identification"]["settings"]
    assert (settings["travel"], settings["speed"], settings["band"], settings["clock"]) == (0.03, 0.2, 0.08, 0.05)
    assert settings["duration"] == 10.0
    result = identify_motor(runner, tmp_path / "s.toml", "--travel", "0.2")
    assert (result.exit_code, result.stderr) == (
        2,
        "Error: settings.travel: expected a number >= 0 and below the band (0.1 m) but found 0.2\n",
    )


def flexible_args(out, order):
    import models

    fmu = str(models.ensure_fmu("flexible_axis", 2))
    return ["identify", fmu, "--input", "motor_current", "--output", "load_position", "--order", str(order)] + [
        "--clock",
        "0.02",
        "-o",
        str(out),
        "--json",
    ]


def test_identify_warns_of_a_poor_fit(runner, tmp_path):  # noqa: F811
    """The flexible axis with its stick-slip friction on: order 4 fits it, order 2 cannot (the resonance)."""
    too_low = invoke(runner, *flexible_args(tmp_path / "m.toml", 2))
    assert too_low.exit_code == 0, too_low.stderr
    assert json.loads(too_low.stdout)["fit_percent"] < 90
    assert re.fullmatch(
        r"Warning: the model fits the validation data to \d+\.\d % only \(friction term included\): try another "
        r"--order, .*\n",
        too_low.stderr,
    )
    right = invoke(runner, *flexible_args(tmp_path / "m.toml", 4))
    found = json.loads(right.stdout)
    assert found["fit_percent"] > 99
    assert found["friction"]["coulomb_A"] == pytest.approx(0.2, rel=0.1)
    assert found["integrator"]["integrator"] is True and found["integrator"]["decided_by"] == "data"
    assert right.stderr == ""


def test_identify_writes_a_model_the_run_accepts(runner, tmp_path):  # noqa: F811
    model = tmp_path / "lm.toml"
    result = identify_motor(runner, model, "--json")
    assert result.exit_code == 0, result.stderr
    found = json.loads(result.stdout)
    poles = sorted(complex(*p).real for p in found["poles"])
    assert poles == pytest.approx([0.8311, 1.0], rel=0.01)  # the paper's poles to 1 %
    assert found["dc_gain_kind"] == "velocity" and found["dc_gain"] == pytest.approx(0.2263, rel=0.01)
    assert found["fit_percent"] > 95
    run = invoke(runner, "run", "paper", "--model", str(model), "--no-logs", "--json")
    assert run.exit_code == 0, run.stderr
    assert json.loads(run.stdout)["rms_error_m"] <= 1.5e-6


def test_identify_reports_the_friction_and_the_integrator_evidence(runner, tmp_path):  # noqa: F811
    shown = identify_motor(runner, tmp_path / "m.toml", friction="physical")
    assert shown.exit_code == 0, shown.stderr
    rows = {line.split("│")[1].strip(): line.split("│")[2].strip() for line in shown.stdout.splitlines() if "│" in line}
    assert rows["DC gain (velocity)"].endswith("m/s per A")
    assert re.fullmatch(
        r"0\.(2[7-9]|3[0-3])\d* A \(d = offset - coulomb sign\(v\) at the current input\)", rows["Coulomb friction"]
    )
    assert rows["experiment"].startswith(
        "triangle +-50 mm at 0.4 m/s, PRBS +-1.5 A (clock 0.1 s), kp 30 A/m, 20 s, band"
    )
    assert re.match(r"\d+\.\d\d % \(NRMSE \S+\), friction included", rows["fit on validation data"])
    found = json.loads(identify_motor(runner, tmp_path / "j.toml", "--json", friction="physical").stdout)
    assert f"moved {found['max_excursion_m'] * 1e3:.3g} mm at most, peak current {found['peak_current_A']:.3g} A" in (
        " ".join(line.split("│")[2].strip() for line in shown.stdout.splitlines() if "│" in line)
    )
    assert rows["integrator"].startswith("integrator (from the data): free pole ")
    forced = identify_motor(runner, tmp_path / "n.toml", "--no-integrator", "--json", friction="physical")
    found = json.loads(forced.stdout)
    assert found["dc_gain_kind"] == "static" and found["integrator"]["decided_by"] == "override"
    assert tomllib.loads((tmp_path / "n.toml").read_text())["identification"]["settings"]["integrator"] is False


def test_identify_errors(runner, tmp_path):  # noqa: F811
    import models

    fmu = str(models.ensure_fmu("linear_motor", 2))
    result = invoke(runner, "identify", fmu, "--input", "u", "--output", "position", "--set", "mass")
    assert (result.exit_code, result.stderr) == (
        2,
        "Error: bad --set 'mass': expected NAME=VALUE, for example friction_model=off\n",
    )
    result = invoke(runner, "identify", fmu, "--input", "u", "--output", "positon", "-o", str(tmp_path / "m.toml"))
    assert result.exit_code == 2
    assert result.stderr.startswith("Error: linear_motor.fmu has no variable 'positon' for the position")
    result = invoke(runner, "identify", fmu, "--output", "position")
    assert result.exit_code == 2 and result.stderr.startswith("Error: Missing option '--input'")
    still = ["--travel", "0", "--amplitude", "0.2", "--clock", "0.01", "--kp", "300", "-o", str(tmp_path / "s.toml")]
    result = invoke(runner, "identify", fmu, "--input", "u", "--output", "position", *still)
    assert result.exit_code == 2
    assert result.stderr.startswith("Error: not enough one-direction motion: ")


@pytest.fixture(scope="module")
def carriage_fmu(tmp_path_factory):
    from tests.cosim.plants import build_carriage

    return build_carriage(tmp_path_factory.mktemp("carriage"))


def test_the_readme_walk_through_on_an_axis_with_its_friction_on(runner, tmp_path, carriage_fmu):  # noqa: F811
    """README "Bring your own FMU": inspect, identify, run, on an FMU that is not ours (pythonfmu, its
    own names, Coulomb friction on, no parameter touched), tuned for a rigid axis with N_min = n."""
    fmu, model = str(carriage_fmu), str(tmp_path / "my_axis.toml")
    shown = invoke(runner, "inspect", fmu)
    assert shown.exit_code == 0 and "x_carriage" in shown.stdout and "iq" in shown.stdout
    found = invoke(runner, "identify", fmu, "--input", "iq", "--output", "x_carriage", "-o", model)
    assert found.exit_code == 0 and found.stderr == "", found.stderr
    tuning = ["--set", "controller.by_kind.offset-free-eompc.n_min=2"]
    tuning += ["--set", "controller.by_kind.offset-free-eompc.estimator.bandwidth_hz=6.0"]
    args = ["run", "--fmu", fmu, "--input", "iq", "--output", "x_carriage", "--model", model, "--no-logs", "--json"]
    run = invoke(runner, *args, *tuning)
    assert run.exit_code == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["rms_error_m"] <= 1.5e-6  # 1.31 um; 51.6 um with the motor's own N_min = 4
    assert abs(summary["moves"][0]["error_at_arrival_m"]) <= 50e-6
