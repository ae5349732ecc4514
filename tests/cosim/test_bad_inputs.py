"""Scenario values out of range, through the real CLI: one line naming the key and its line (or
"from --set"), exit 2, before any FMU is extracted or any memory spent (nothing in TMPDIR).

The outputs are in test_bad_inputs_outputs.py, the sweeps in test_bad_inputs_sweep.py.
"""

from __future__ import annotations

import json
import math
import shutil
import tomllib
from typing import Any

import pytest
from bad_inputs import assert_error, cosim, private_tmp_fixture  # noqa: F401  # the fixture private_tmp

from cosim import scenario
from cosim.scenario_ranges import MAX_HORIZON, MAX_SAMPLES

pytestmark = pytest.mark.usefixtures("private_tmp")

MOTOR = "scenario 'motor'"
NAME_RULE = "expected 1 to 64 letters, digits, '.', '_' or '-', not starting with '.' or '-' (it names the log files)"

CASES = [
    ("duration=inf", "duration (from --set): expected a finite number, found inf"),
    ("duration=nan", "duration (from --set): expected a finite number, found nan"),
    ("duration=-1", "duration (from --set): expected a positive run length in seconds, found -1.0"),
    (
        "duration=1e7",
        f"duration (from --set): expected at most {MAX_SAMPLES} samples of 0.01 s (10000 s), "
        "found 1e+07 s (1e+09 samples)",
    ),
    ("noise.seed=-1", "noise.seed (from --set): expected a seed >= 0, found -1"),
    ("noise.std=nan", "noise.std (from --set): expected a finite number, found nan"),
    ("noise.std=inf", "noise.std (from --set): expected a finite number, found inf"),
    ("noise.std=-1e-6", "noise.std (from --set): expected a standard deviation in [0, 1] m, found -1e-06"),
    ("noise.std=2", "noise.std (from --set): expected a standard deviation in [0, 1] m, found 2.0"),
    (
        "controller.n_max=100000",
        f"controller.n_max (from --set): expected a horizon of at most {MAX_HORIZON} samples, found 100000",
    ),
    ("summary.rms_window=0", "summary.rms_window (from --set): expected a window > 0 s, found 0.0"),
    ("summary.rms_window=nan", "summary.rms_window (from --set): expected a finite number, found nan"),
    ("summary.settle_band=-1", "summary.settle_band (from --set): expected a band > 0 m, found -1.0"),
    ("moves.0.motion_time=nan", "moves.0.motion_time (from --set): expected a finite number, found nan"),
    ("moves.0.target=inf", "moves.0.target (from --set): expected a finite number, found inf"),
    ("moves.0.time=-0.1", "moves.0.time (from --set): expected request times >= 0 in increasing order, found -0.1"),
    ("plant.parameters.mass=nan", "plant.parameters.mass (from --set): expected a finite number, found nan"),
    ("controller.model.A.0.1=inf", "controller.model.A.0.1 (from --set): expected a finite number, found inf"),
    ("controller.bd=nan", "controller.bd (from --set): expected a finite number, found nan"),
    ("controller.u_min=[-3, -3]", "controller.u_min (from --set): expected a scalar or 1 values but found 2"),
    ("controller.E=[[1, 2]]", "controller.E (from --set): expected (2, 1) but found (1, 2)"),
    (
        "controller.estimator.gain=[1]",
        "controller.estimator.gain (from --set): estimator gain: expected a size for 3 estimated states but found 1",
    ),
    (
        "controller.estimator.bandwidth_hz=1e300",
        "controller.estimator.bandwidth_hz (from --set): pole placement for poles [0j, 0j, 0j] failed: at least one "
        "of the requested pole is repeated more than rank(B) times",
    ),
    (
        "controller.model.C=[[0, 0]]",
        "controller.model (from --set): (C, A): expected a detectable pair but an unstable mode is unobservable",
    ),
    (
        "plant.fmu=builtin:nosuch",
        "plant.fmu (from --set): unknown built-in plant 'nosuch', expected one of builtin:linear_motor, "
        "builtin:flexible_axis or an FMU path",
    ),
    ('plant.fmu=""', "plant.fmu (from --set): expected builtin:NAME or the path of an .fmu file, found ''"),
    ('name="../../x"', f"name (from --set): {NAME_RULE}, found '../../x'"),
    ('name="a/b"', f"name (from --set): {NAME_RULE}, found 'a/b'"),
    ('name=""', f"name (from --set): {NAME_RULE}, found ''"),
    ('name="-x"', f"name (from --set): {NAME_RULE}, found '-x'"),
]


@pytest.mark.parametrize(("item", "message"), CASES, ids=[c[0] for c in CASES])
def test_a_value_out_of_range_is_one_line_before_any_work(item, message, private_tmp):
    result = cosim("run", "--set", item)
    assert_error(result, f"{MOTOR}: {message}")
    assert not (private_tmp / "logs").exists()  # no run started: it would have written its logs there


def test_a_value_in_a_file_is_reported_at_its_line(tmp_path):
    text = scenario.builtin_text("motor")
    lines = text.splitlines()
    number = next(i for i, line in enumerate(lines, start=1) if line.startswith("duration"))
    lines[number - 1] = "duration = inf"
    path = tmp_path / "s.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert_error(cosim("run", str(path)), f"{path}: duration (line {number}): expected a finite number, found inf")
    lines[number - 1] = "duration = 2.5"
    name_line = next(i for i, line in enumerate(lines, start=1) if line.startswith("name"))
    lines[name_line - 1] = 'name = "../up"'
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert_error(cosim("run", str(path)), f"{path}: name (line {name_line}): {NAME_RULE}, found '../up'")


def numeric_keys(data: Any, path: tuple[str, ...] = ()) -> list[tuple[str, Any]]:
    """Every number of a TOML document by dotted key (list items by index)."""
    if isinstance(data, dict):
        return [kv for key, value in data.items() for kv in numeric_keys(value, (*path, key))]
    if isinstance(data, list):
        return [kv for i, value in enumerate(data) for kv in numeric_keys(value, (*path, str(i)))]
    if isinstance(data, (int, float)) and not isinstance(data, bool):
        return [(".".join(path), data)]
    return []


INTEGER_OUT_OF_RANGE = {"n_max": 0, "n_min": 0, "n_min_moving": 0, "seed": -1, "fmi_version": 4, "input_delay": -1}
BUILTINS = ("motor", "paper", "flexible")


@pytest.mark.parametrize("name", BUILTINS)
def test_every_numeric_key_of_a_builtin_scenario_has_a_range(name):
    """Each number of the built-in file, set to a value out of its range (NaN for a real number), is
    refused at load with a message that names that key (and says it came from --set)."""
    keys = numeric_keys(tomllib.loads(scenario.builtin_text(name)))
    assert len(keys) > 10
    for key, value in keys:
        bad = INTEGER_OUT_OF_RANGE[key.rsplit(".", 1)[-1]] if isinstance(value, int) else math.nan
        with pytest.raises(scenario.ScenarioError) as caught:
            scenario.load(name, [f"{key}={json.dumps(bad) if bad == bad else 'nan'}"])
        message = str(caught.value)
        assert message.startswith(f"scenario {name!r}: "), message
        assert " (from --set): " in message, message
        named = message.split(" (from --set)")[0].removeprefix(f"scenario {name!r}: ")
        assert key == named or key.startswith(named + ".") or named.startswith(key), (key, message)


def test_an_explicit_set_wins_over_the_files_by_kind_tuning():
    """motor tunes offset-free EOMPC with [controller.by_kind.offset-free-eompc] n_min = 3; an explicit
    --set controller.n_min applies to every kind, --set controller.by_kind.KIND.n_min to one."""
    base = scenario.load("motor")
    assert base.controller_for("offset-free-eompc").settings.n_min == 3
    assert base.controller_for("eompc").settings.n_min == 6
    s = scenario.load("motor", ["controller.n_min=4"])
    assert [s.controller_for(k).settings.n_min for k in scenario.KINDS] == [4, 4, 4]
    s = scenario.load("motor", ["controller.estimator.bandwidth_hz=5"])
    assert s.controller_for("offset-free-eompc").settings.estimator.bandwidth_hz == 5
    s = scenario.load("motor", ["controller.by_kind.eompc.n_min=5"])
    assert [s.controller_for(k).settings.n_min for k in scenario.KINDS] == [3, 5, 6]


def test_a_set_fmu_path_is_relative_to_the_working_directory(private_tmp):
    """--set plant.fmu=lm.fmu on a built-in scenario is ./lm.fmu, not one in the package's folder."""
    import models

    shutil.copy(models.ensure_fmu("linear_motor", 2), private_tmp / "lm.fmu")
    result = cosim("run", "--set", "plant.fmu=lm.fmu", "--set", "duration=0.2", "--no-logs", "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["fmu"] == str(private_tmp / "lm.fmu")
    # the same key written in a file stays relative to that file's folder
    (private_tmp / "sub").mkdir()
    text = scenario.builtin_text("motor").replace('fmu = "builtin:linear_motor"', 'fmu = "lm.fmu"')
    assert 'fmu = "lm.fmu"' in text
    (private_tmp / "sub" / "s.toml").write_text(text, encoding="utf-8")
    assert scenario.load(str(private_tmp / "sub" / "s.toml")).fmu_path() == private_tmp / "sub" / "lm.fmu"
    assert scenario.load("sub/s.toml", ["plant.fmu=lm.fmu"]).fmu_path() == private_tmp / "lm.fmu"


def test_a_size_error_of_another_kind_chosen_on_the_command_line_names_its_key(private_tmp):
    """The [controller] settings suit the scenario's kind (EOMPC: 2 estimated states) but not the kind
    that `--controller` picks (3 states): one line at the key, before any work."""
    sets = ["controller.kind='eompc'", "controller.estimator.gain=[]", "controller.estimator.poles=[0.5, 0.6]"]
    args = [arg for item in sets for arg in ("--set", item)]
    assert cosim("run", "paper", *args, "--no-logs").exit_code == 0  # as its own kind it runs
    result = cosim("run", "paper", *args, "--controller", "offset-free-eompc", "--no-logs")
    assert_error(
        result,
        "scenario 'paper': controller.estimator.poles (from --set): estimator poles: expected a size for 3 "
        "estimated states but found 2 (for controller kind 'offset-free-eompc')",
    )
    assert not (private_tmp / "logs").exists()


def _line_of_n_min() -> int:
    """The line of the motor file's per-kind n_min (the second `n_min = ` line)."""
    lines = scenario.builtin_text("motor").splitlines()
    return [i for i, line in enumerate(lines, 1) if line.startswith("n_min = ")][1]


def test_an_n_min_too_short_for_the_model_names_its_key(private_tmp):
    """The motor's tuning (N_min = 3) with a model of order 4 (n/m = 4): refused at load, at the key."""
    from importlib import resources

    model = str(resources.files("cosim").joinpath("scenarios", "flexible_axis.model.toml"))
    assert_error(
        cosim("run", "--model", model, "--no-logs"),
        f"scenario 'motor': controller.by_kind.offset-free-eompc.n_min (line {_line_of_n_min()}): expected at "
        "least n/m = 4 samples (to reach rest from any state) but found 3",
    )
