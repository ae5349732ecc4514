"""The command line on real runs: the real FMU, the real controllers, real log files."""

import json
import re

import pytest
from click.testing import CliRunner

from cosim.cli import cli
from tests.cosim.test_reference_figures import PUBLISHED_ENERGY_A2, STORED

RUN_KEYS = {
    "scenario",
    "controller",
    "energy_A2",
    "rms_error_m",
    "max_abs_current_A",
    "moves",
    "final_disturbance_estimate_A",
    "controller_time_s",
    "real_time_factor",
    "logs",
}


@pytest.fixture
def runner():
    return CliRunner(env={"COLUMNS": "200"})  # wide enough that rich tables do not wrap names


def invoke(runner, *args):
    return runner.invoke(cli, list(args), catch_exceptions=False)


def test_run_json_is_one_object_with_the_promised_keys(runner, tmp_path):
    result = invoke(runner, "run", "--json", "--out", str(tmp_path / "r"))
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)  # nothing else on stdout
    assert summary.keys() >= RUN_KEYS
    assert (summary["scenario"], summary["controller"]) == ("motor", "offset-free-eompc")
    assert {"error_at_arrival_m", "settling_time_s"} <= summary["moves"][0].keys()
    assert {"median", "p99", "max"} <= summary["controller_time_s"].keys()
    for kind in ("rrd", "mcap", "summary"):
        assert summary["logs"][kind].startswith(str(tmp_path / "r"))
    assert json.loads((tmp_path / "r.json").read_text())["energy_A2"] == summary["energy_A2"]


def test_run_prints_a_readable_table(runner):
    result = invoke(runner, "run", "paper", "--controller", "eompc", "--no-logs")
    assert result.exit_code == 0, result.stderr
    for text in (
        "paper / eompc",
        "energy sum u^2",
        "error at requested arrival",
        "settling time",
        "real-time factor",
        "controller step median / p99 / max",
    ):
        assert text in result.stdout


def test_no_logs_writes_nothing(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = invoke(runner, "run", "--no-logs", "--json")
    assert result.exit_code == 0
    assert json.loads(result.stdout)["logs"] == {"rrd": None, "mcap": None, "summary": None}
    assert list(tmp_path.iterdir()) == []


def test_too_short_a_motion_time_is_time_optimal_not_an_error(runner):
    result = invoke(runner, "run", "--set", "moves.0.motion_time=0.1", "--no-logs", "--json")
    assert result.exit_code == 0, result.stderr
    move = json.loads(result.stdout)["moves"][0]
    assert move["time_optimal"] is True
    assert move["planned_motion_time_s"] > 0.1
    assert json.loads(result.stdout)["max_abs_current_A"] == pytest.approx(3.0, abs=1e-6)


def test_a_variable_the_fmu_does_not_have(runner):
    result = invoke(runner, "run", "--set", "plant.variables.position=positon", "--no-logs")
    assert result.exit_code == 2
    assert result.stderr == (
        "Error: linear_motor.fmu has no variable 'positon' for the position; close names: position "
        "(outputs it has: position, velocity, disturbance, cogging, stuck)\n"
    )


def test_a_parameter_the_fmu_does_not_have(runner):
    result = invoke(runner, "run", "--set", "plant.parameters.mas=5", "--no-logs")
    assert result.exit_code == 2
    assert result.stderr.startswith("Error: linear_motor.fmu has no parameter 'mas'; close names: mass")


def test_build_and_inspect(runner, tmp_path):
    result = invoke(runner, "build", "--out", str(tmp_path))
    assert result.exit_code == 0, result.stderr
    paths = result.stdout.split()
    assert [p.rsplit("/", 1)[-1] for p in paths] == [
        "linear_motor.fmu",
        "linear_motor_fmi3.fmu",
        "flexible_axis.fmu",
        "flexible_axis_fmi3.fmu",
    ]
    for path, version in zip(paths[:2], ("2.0", "3.0"), strict=True):
        shown = invoke(runner, "inspect", path)
        assert shown.exit_code == 0
        assert f"FMI {version}, co-simulation" in shown.stdout
        for name in ("u", "position", "velocity", "disturbance", "stuck", "mass", "friction_model"):
            assert name in shown.stdout


def test_compare_shows_the_published_figures_for_the_paper_motor_only(runner, tmp_path):
    flexible = invoke(runner, "compare", "flexible", "--no-logs", "--out", str(tmp_path / "f"))
    assert flexible.exit_code == 0, flexible.stderr
    assert not re.search(r"\[(\d|-\]|guaranteed|approx)", flexible.stdout)  # no published cells
    assert "Table I of the paper is for its linear motor" in flexible.stdout
    data = json.loads(invoke(runner, "compare", "flexible", "--no-logs", "--json", "--out", str(tmp_path / "j")).stdout)
    assert data["published"] is None
    motor = invoke(runner, "compare", "motor", "--no-logs", "--out", str(tmp_path / "m"))
    assert "published figures in [brackets]" in motor.stdout and "[122.52]" in motor.stdout


def test_compare_json_reproduces_table_one(runner, tmp_path):
    result = invoke(runner, "compare", "--json", "--out", str(tmp_path))
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    runs = {r["controller"]: r for r in data["runs"]}
    published = data["published"]
    stored = json.loads(STORED.read_text(encoding="utf-8"))
    assert set(runs) == {"offset-free-eompc", "eompc", "offset-free-mpc"}
    for kind, r in runs.items():
        assert published[kind]["energy_A2"] == PUBLISHED_ENERGY_A2[kind]
        assert r["energy_A2"] == pytest.approx(stored[f"paper/{kind}"]["energy_A2"], rel=1e-9), kind  # pinned
    of, mpc, eo = runs["offset-free-eompc"], runs["offset-free-mpc"], runs["eompc"]
    assert of["energy_A2"] <= 0.85 * mpc["energy_A2"]
    assert of["rms_error_m"] <= 1.5e-6 and mpc["rms_error_m"] <= 1.5e-6  # equal accuracy: the noise level
    assert 0.3e-3 <= eo["rms_error_m"] <= 3e-3  # of the order of 1 mm
    assert of["final_disturbance_estimate_A"] == pytest.approx(0.369, abs=5e-3)
    names = sorted(p.rsplit("/", 1)[-1] for p in data["figures"])
    assert names == ["fig4-motion.png", "fig5-disturbance.png", "fig6-disturbance-detail.png"]
    for path in data["figures"]:
        with open(path, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from cosim import master, scenario

    stem = tmp_path_factory.mktemp("view") / "run"
    return master.run(scenario.load("paper"), logs=["rrd"], out=stem).summary.logs["rrd"]


def test_view_without_a_display_says_what_to_run(recording, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = CliRunner().invoke(cli, ["view", recording], catch_exceptions=False)
    assert result.exit_code == 1
    assert result.stderr == (
        "Error: no display here (DISPLAY and WAYLAND_DISPLAY are not set) for the native viewer; "
        f"run `rerun {recording}` on a machine with a display, or serve it here with "
        f"`cosim view --web {recording}` and open the printed address\n"
    )


def test_view_web_serves_on_loopback_until_interrupted(recording):
    import signal
    import subprocess
    import sys
    import urllib.request

    from cosim.viewer import free_port

    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim", "view", "--web", "--port", str(port), recording],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stderr.readline()
        # The page, and the gRPC proxy it streams from (in its query), both on loopback.
        assert re.fullmatch(
            rf"Web viewer of {re.escape(recording)} at http://127\.0\.0\.1:{port}/"
            r"\?url=rerun%2Bhttp%3A%2F%2F127\.0\.0\.1%3A\d+%2Fproxy \(127\.0\.0\.1 only; Ctrl-C to stop\)\n",
            line,
        ), line
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as response:
            assert response.status == 200
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "Stopping the web viewer" in err


def test_run_maps_an_fmu_by_variable_names(runner, fmu_dir):
    import models

    fmu = models.ensure_fmu("linear_motor", 3)
    result = invoke(runner, "run", "--fmu", str(fmu), "--input", "u", "--output", "position", "--no-logs", "--json")
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["fmu"] == str(fmu)
    assert summary["final_disturbance_acting_A"] is None  # not mapped, so not logged
    assert summary["rms_error_m"] <= 1.5e-6


def test_run_drives_another_plant_without_the_scenarios_plant_parameters(runner, fmu_dir):
    """The motor scenario's [plant.parameters] (friction_model, ...) belong to the linear motor: with
    --fmu they are dropped, and --set plant.parameters.NAME reaches the new FMU."""
    from importlib import resources

    import models

    fmu = str(models.ensure_fmu("flexible_axis", 2))
    model = str(resources.files("cosim").joinpath("scenarios", "flexible_axis.model.toml"))
    args = ["run", "--fmu", fmu, "--input", "motor_current", "--output", "load_position", "--model", model, "--no-logs"]
    # the motor's own tuning (N_min = 3, its 0.3 A Coulomb friction) does not fit this order-4 axis
    args += ["--set", "controller.by_kind.offset-free-eompc.n_min=4"]
    args += ["--set", "controller.by_kind.offset-free-eompc.friction_coulomb=0"]
    result = invoke(runner, *args, "--json", "--set", "plant.parameters.friction=off")
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["fmu"] == fmu
    assert abs(summary["moves"][0]["error_at_arrival_m"]) < 20e-6
    result = invoke(runner, *args, "--set", "plant.parameters.mass=5")
    assert result.exit_code == 2
    assert result.stderr.startswith("Error: flexible_axis.fmu has no parameter 'mass'; close names: ")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--input", "u", "--output", "velocity"],
            "linear_motor.fmu: variable 'velocity' for the position has unit 'm/s', expected 'm' (outputs it has: "
            "position [m], velocity [m/s], disturbance [A], cogging [A], stuck [no unit])",
        ),
        (
            ["--input", "position", "--output", "position"],
            "linear_motor.fmu: variable 'position' for the input has causality 'output', expected input "
            "(inputs it has: u)",
        ),
        (
            ["--input", "current", "--output", "position"],
            "linear_motor.fmu has no variable 'current' for the input (inputs it has: u)",
        ),
        (
            ["--input", "u", "--output", "position", "--velocity", "speed"],
            "linear_motor.fmu has no variable 'speed' for the velocity "
            "(outputs it has: position, velocity, disturbance, cogging, stuck)",
        ),
    ],
)
def test_a_mapping_the_fmu_cannot_take_is_refused_before_the_run(runner, args, message):
    result = invoke(runner, "run", *args, "--no-logs")
    assert result.exit_code == 2
    assert result.stderr == f"Error: {message}\n"


def test_run_with_a_model_file(runner, tmp_path):
    model = tmp_path / "axis.toml"
    model.write_text(
        "[model]\ndt = 0.01\nA = [[1.8311, -0.8311], [1.0, 0.0]]\nB = [[0.0156], [0.0]]\nC = [[0.0144, 0.0101]]\n"
    )
    paper = json.loads(invoke(runner, "run", "paper", "--no-logs", "--json").stdout)
    from_file = json.loads(invoke(runner, "run", "paper", "--model", str(model), "--no-logs", "--json").stdout)
    assert from_file["energy_A2"] == paper["energy_A2"]
    model.write_text("[model]\ndt = 0.01\nA = [[1.0]]\nB = [[1.0], [0.0]]\n")
    result = invoke(runner, "run", "--model", str(model), "--no-logs")
    assert result.exit_code == 2
    assert result.stderr == f"Error: {model}: model (line 1): missing key 'C'\n"
    result = invoke(runner, "run", "--model", str(tmp_path / "none.toml"), "--no-logs")
    assert result.stderr == f"Error: model file '{tmp_path / 'none.toml'}' does not exist\n"


def test_sweep_writes_the_table_and_resumes(runner, tmp_path):
    args = [
        "sweep",
        "paper",
        "--vary",
        "moves.0.motion_time=0.3,0.6",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
        "--json",
    ]
    first = json.loads(invoke(runner, *args).stdout)
    assert (first["executed"], first["skipped"], first["failed"]) == (2, 0, 0)
    assert [r["moves.0.motion_time"] for r in first["rows"]] == [0.3, 0.6]
    assert [r["move0_time_optimal"] for r in first["rows"]] == [True, False]
    assert first["figures"] == [str(tmp_path / "energy-vs-motion-time.png")]
    again = json.loads(invoke(runner, *args).stdout)
    assert (again["executed"], again["skipped"]) == (0, 2)
    result = invoke(runner, "sweep", "paper", "--vary", "moves.0.motion_time=0.3:", "--out", str(tmp_path / "x"))
    assert result.exit_code == 2 and result.stderr.startswith("Error: ") and result.stderr.count("\n") == 1
