"""`cosim export` and `cosim run --controller-fmu` on the command line: what is written and printed,
and one-line errors with exit 2 on bad input."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import pytest
from click.testing import CliRunner
from export_fmu_builds import controller_fmu

import models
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


def test_export_writes_the_c_sources_and_the_fmu_and_prints_the_memory(runner, tmp_path):
    out = tmp_path / "exported"
    result = invoke(runner, "export", "paper", "--controller", "eompc", "--out", str(out), "--fmi-version", "3")
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0] == f"C sources: {out / 'c'} (daqp/, eompc.c, eompc.h, eompc_config.h, eompc_data.c, eompc_data.h)"
    memory = re.fullmatch(
        r"memory: (\d+) bytes allocated once by eompc_create \(eompc_memory_bytes\(\)\), then nothing", lines[1]
    )
    assert memory is not None and int(memory.group(1)) > 0
    assert re.fullmatch(
        r"tables: n = 2, nd = 0, m = 1, p = 1, N_min = 6, N_max = 80, dt = 0\.01 s; "
        r"constant tables \d+ bytes \(eompc_data\.c\)",
        lines[2],
    )
    fmu = out / "paper_eompc_fmi3.fmu"
    assert lines[3:] == [f"FMU (FMI 3.0): {fmu}"]
    with zipfile.ZipFile(fmu) as archive:
        names = set(archive.namelist())
        glue = {name: archive.read(f"sources/{name}") for name in ("fmi3Functions.c", "fmi3Unsupported.c")}
    for name, text in glue.items():  # the plants' glue itself, not a copy of it
        assert text == (Path(models.__file__).parent / "src" / name).read_bytes(), name
    assert {"modelDescription.xml", "resources/controller.json", "sources/buildDescription.xml"} <= names
    assert {
        "sources/eompc.c",
        "sources/daqp/src/daqp.c",
        "sources/controller_instance.c",
        "sources/fmi3Functions.c",
    } <= names
    assert not (out / "paper_eompc.fmu").exists()


def test_export_without_fmu_writes_only_the_c_sources(runner, tmp_path):
    result = invoke(runner, "export", "paper", "--out", str(tmp_path), "--no-fmu")
    assert result.exit_code == 0, result.output
    assert len(result.stdout.splitlines()) == 3
    assert (tmp_path / "c" / "eompc_data.c").is_file()
    assert not list(tmp_path.glob("*.fmu"))


def test_export_of_offset_free_mpc_is_a_one_line_error(runner, tmp_path):
    result = invoke(runner, "export", "paper", "--controller", "offset-free-mpc", "--out", str(tmp_path))
    assert_one_line_error(
        result, "--controller offset-free-mpc: only the EOMPC kinds are exported (offset-free-eompc, eompc)"
    )
    assert not list(tmp_path.iterdir())


def test_export_of_an_unknown_kind_or_scenario_is_exit_2(runner, tmp_path):
    result = invoke(runner, "export", "paper", "--controller", "pid", "--out", str(tmp_path))
    assert result.exit_code == 2 and "Invalid value for '--controller'" in result.stderr
    result = invoke(runner, "export", "no-such-scenario", "--out", str(tmp_path))
    assert result.exit_code == 2
    assert result.stderr.startswith("Error: ") and result.stderr.count("\n") == 1
    assert "no-such-scenario" in result.stderr


def test_run_with_a_controller_fmu_says_which_fmu_ran(runner):
    fmu = controller_fmu("paper", "offset-free-eompc", 3)
    result = invoke(runner, "run", "paper", "--controller-fmu", str(fmu), "--no-logs", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["controller_fmu"] == str(fmu)
    assert summary["controller"] == "offset-free-eompc" and summary["steps"] == 250 and summary["status"] == "ok"
    table = CliRunner(env={"COLUMNS": "250"}).invoke(cli, ["run", "paper", "--controller-fmu", str(fmu), "--no-logs"])
    assert table.exit_code == 0, table.output
    assert re.search(rf"│ controller FMU +│ +{re.escape(str(fmu))} │", table.stdout), table.stdout


def test_run_with_a_plant_fmu_as_controller_fmu_is_a_one_line_error(runner):
    import models

    plant = models.ensure_fmu("linear_motor", 2)
    result = invoke(runner, "run", "paper", "--controller-fmu", str(plant), "--no-logs")
    assert result.exit_code == 2
    assert result.stderr.startswith("Error: linear_motor.fmu is not a controller FMU of `cosim export` (its ")
    assert result.stderr.count("\n") == 1
