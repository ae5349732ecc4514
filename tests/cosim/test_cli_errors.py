"""The command line on bad input: one line `Error: ...` on stderr, exit 2, no traceback.

These need no FMU run; the errors that come from a real FMU are in test_cli.py.
"""

import re
import zipfile

import pytest
from click.testing import CliRunner

from cosim.cli import cli


@pytest.fixture
def runner():
    return CliRunner()


def invoke(runner, *args):
    return runner.invoke(cli, list(args), catch_exceptions=False)


def assert_one_line_error(result, message, code=2):
    assert result.exit_code == code, result.output
    assert result.stdout == ""
    assert result.stderr == f"Error: {message}\n"
    assert "Traceback" not in result.output


def test_version_and_help(runner):
    result = invoke(runner, "--version")
    assert result.exit_code == 0
    assert re.fullmatch(r"cosim, version \d+\.\d+\.\d+\n", result.stdout)
    for command in ("run", "compare", "build", "inspect", "view", "scenario", "identify", "sweep"):
        result = invoke(runner, command, "--help")
        assert result.exit_code == 0, command
        assert "Usage: cli" in result.stdout or "Usage: cosim" in result.stdout
    assert "Examples:" in invoke(runner, "run", "--help").stdout


def test_scenario_show_prints_the_builtin_file(runner):
    from cosim.scenario import builtin_text

    result = invoke(runner, "scenario", "show", "paper")
    assert result.exit_code == 0
    assert result.stdout == builtin_text("paper")


def test_unknown_scenario(runner):
    assert_one_line_error(
        invoke(runner, "run", "nosuch"), "unknown scenario 'nosuch': expected a file or one of motor, paper, flexible"
    )
    assert_one_line_error(
        invoke(runner, "scenario", "show", "nosuch"),
        "unknown scenario 'nosuch': expected a file or one of motor, paper, flexible",
    )


def test_unknown_controller(runner):
    result = invoke(runner, "run", "--controller", "pid")
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1
    assert result.stderr.startswith("Error: Invalid value for '--controller': 'pid' is not one of")


def test_bad_set(runner):
    assert_one_line_error(
        invoke(runner, "run", "--set", "mass"),
        "bad --set 'mass': expected key=value, for example plant.parameters.mass=5.5",
    )
    assert_one_line_error(
        invoke(runner, "run", "--set", "controller.n_max=lots"),
        "scenario 'motor': controller.n_max (from --set): expected an integer, found the string 'lots'",
    )


def test_target_outside_the_position_bounds(runner):
    assert_one_line_error(
        invoke(runner, "run", "--set", "moves.0.target=0.3"),
        "scenario 'motor': moves.0.target (from --set): target 0.3 m is outside the position bounds [-0.25, 0.25] m",
    )


def test_malformed_toml(runner, tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\nduration = \n')
    result = invoke(runner, "run", str(path))
    assert result.exit_code == 2
    assert re.fullmatch(rf"Error: {re.escape(str(path))}: malformed TOML: .*\(at line 2, column \d+\)\n", result.stderr)


def test_missing_scenario_file(runner, tmp_path):
    path = tmp_path / "nope.toml"
    assert_one_line_error(invoke(runner, "run", str(path)), f"scenario file '{path}' does not exist")


def test_missing_fmu_file(runner, tmp_path):
    path = tmp_path / "missing.fmu"
    assert_one_line_error(invoke(runner, "run", "--fmu", str(path), "--no-logs"), f"FMU '{path}' does not exist")
    assert_one_line_error(invoke(runner, "inspect", str(path)), f"FMU '{path}' does not exist")


def test_a_file_that_is_not_an_fmu(runner, tmp_path):
    path = tmp_path / "notes.fmu"
    path.write_text("just text\n")
    assert_one_line_error(invoke(runner, "inspect", str(path)), f"'{path}' is not an FMU: File is not a zip file")


def test_model_exchange_only_fmu(runner, tmp_path):
    path = tmp_path / "me_only.fmu"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr(
            "modelDescription.xml",
            """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="me" guid="{00000000-0000-0000-0000-000000000001}"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="me"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous">
      <Real start="0"/></ScalarVariable>
    <ScalarVariable name="position" valueReference="1" causality="output" variability="continuous">
      <Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>
""",
        )
    assert_one_line_error(
        invoke(runner, "run", "--fmu", str(path), "--no-logs"),
        "me_only.fmu is a Model Exchange FMU only; the master needs a co-simulation FMU",
    )


def test_view_refuses_what_is_not_a_recording(runner, tmp_path):
    missing = tmp_path / "run.rrd"
    assert_one_line_error(invoke(runner, "view", str(missing)), f"recording '{missing}' does not exist")
    other = tmp_path / "run.mcap"
    other.write_bytes(b"")
    assert_one_line_error(
        invoke(runner, "view", str(other)), f"'{other}' is not a Rerun recording: expected a .rrd file"
    )


def test_the_exit_codes_are_in_the_top_level_help(runner):
    text = invoke(runner, "--help").stdout
    assert re.search(r"Exit codes:\s+0  done\s+1  a run, an experiment or the viewer failed", text), text
    assert "with failed runs" in text and re.search(r"\s2  bad input, before any work", text)


def test_debug_shows_the_traceback_but_keeps_the_exit_code():
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "cosim", "--debug", "run", "--set", "duration=inf"], capture_output=True, text=True
    )
    assert done.returncode == 2
    assert "Traceback (most recent call last)" in done.stderr
    assert done.stderr.endswith("Error: scenario 'motor': duration (from --set): expected a finite number, found inf\n")
