"""FMI behaviour of the flexible-axis FMUs: validation, standalone simulation, FMI 2.0 = FMI 3.0, FMU
state across processes, reset, and refused values with a message that names the variable and the value."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from flexible_axis_harness import DEFAULTS, OUTPUTS, VERSIONS, motion_input
from fmpy import read_model_description
from fmpy.validation import validate_fmu

ERROR = 3
HERE = Path(__file__).resolve().parent
VALUE_REFERENCES = {
    "time": 0,
    "motor_current": 1,
    "load_position": 10,
    "load_velocity": 11,
    "motor_position": 12,
    "motor_velocity": 13,
    "friction_current": 14,
    "stuck": 15,
    "motor_mass": 20,
    "load_mass": 21,
    "stiffness": 22,
    "coupling_damping": 23,
    "motor_damping": 24,
    "load_damping": 25,
    "force_constant": 26,
    "coulomb_current": 27,
    "static_current": 28,
    "friction": 29,
    "initial_position": 30,
    "internal_step": 31,
}
"""As documented in models/flexible_axis/README.md."""


@pytest.mark.parametrize("version", VERSIONS)
def test_validate_fmu_reports_no_problems(axis_fmus, version):
    assert validate_fmu(str(axis_fmus[version])) == []


@pytest.mark.parametrize("version", VERSIONS)
def test_archive_holds_the_plant_and_the_shared_glue(axis_fmus, version):
    assert axis_fmus[version].name == ("flexible_axis.fmu" if version == 2 else "flexible_axis_fmi3.fmu")
    names = set(zipfile.ZipFile(axis_fmus[version]).namelist())
    platform = "linux64" if version == 2 else "x86_64-linux"
    assert {
        "modelDescription.xml",
        f"binaries/{platform}/flexible_axis.so",
        "sources/physics.c",
        "sources/plant.c",
        "sources/instance.c",
        "sources/model_variables.h",
        f"sources/fmi{version}Functions.c",
    } <= names
    assert not any(n.endswith(".csv") or "cogging" in n for n in names)  # nothing of the linear motor
    configuration = read_model_description(str(axis_fmus[version])).buildConfigurations[0]
    assert configuration.modelIdentifier == "flexible_axis"
    assert configuration.sourceFileSets[0].sourceFiles == [
        "physics.c",
        "plant.c",
        "instance.c",
        f"fmi{version}Functions.c",
    ]


@pytest.mark.parametrize("version", VERSIONS)
def test_variables_value_references_units_and_defaults_are_the_documented_ones(axis_descriptions, version):
    variables = {v.name: v for v in axis_descriptions[version].modelVariables}
    assert {name: v.valueReference for name, v in variables.items()} == VALUE_REFERENCES
    for name, value in DEFAULTS.items():
        assert float(variables[name].start) == value, name
    units = {name: v.unit for name, v in variables.items() if v.unit}
    assert units["motor_current"] == "A" and units["load_position"] == "m" and units["stiffness"] == "N/m"
    assert variables["motor_current"].causality == "input"
    assert [n for n, v in variables.items() if v.causality == "output"] == list(OUTPUTS)
    assert variables["friction"].type == "Enumeration" and int(variables["friction"].start) == 1


@pytest.mark.parametrize("version", VERSIONS)
def test_simulate_fmu_runs_standalone(axis_fmus, version):
    signal = np.array(
        [(0.0, 0.0), (0.1, 1.0), (0.35, -0.8), (0.6, 0.0)], dtype=[("time", float), ("motor_current", float)]
    )
    result = fmpy.simulate_fmu(
        str(axis_fmus[version]),
        stop_time=1.0,
        output_interval=0.01,
        input=signal,
        start_values={"friction": 1, "initial_position": 0.1},
    )
    assert len(result) == 101
    assert result["time"][-1] == pytest.approx(1.0, abs=1e-12)
    assert result["load_position"][0] == 0.1
    assert np.all(np.isfinite(result["load_position"]))
    assert result["load_position"].max() > 0.12  # moved under 1 A
    assert set(result.dtype.names) >= set(OUTPUTS)
    default = fmpy.simulate_fmu(str(axis_fmus[version]))  # the default experiment alone
    assert default["time"][-1] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("friction", ["off", "physical"])
def test_fmi2_and_fmi3_give_identical_trajectories(axis_sim, friction):
    currents = motion_input(300)
    rows = {v: axis_sim(v, friction=friction, initial_position=0.2).run(currents, 0.01) for v in VERSIONS}
    assert rows[2] == rows[3]  # bit for bit
    if friction == "physical":
        stuck = [r[5] for r in rows[2]]
        assert any(stuck) and not all(stuck), "the input must stick and slip"


@pytest.mark.parametrize("version", VERSIONS)
def test_start_values_and_names_follow_the_model_description(axis_sim, axis_descriptions, version):
    s = axis_sim(version, initialise=False)
    for v in axis_descriptions[version].modelVariables:
        if v.start is not None:
            assert s.get(v.name) == pytest.approx(float(v.start), abs=0.0), v.name
        bad = 99 if v.type in ("Enumeration", "Integer") else (True if v.type == "Boolean" else math.nan)
        status, message = s.refused(lambda: s.set(v.name, bad))
        assert status == ERROR
        assert v.name in message, (v.name, message)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize(
    ("name", "value", "expected"),
    [
        ("motor_mass", 0.0, "motor_mass = 0 is out of range"),
        ("motor_mass", -3.0, "motor_mass = -3 is out of range"),
        ("load_mass", 0.0, "load_mass = 0 is out of range"),
        ("stiffness", 0.0, "stiffness = 0 is out of range"),
        ("stiffness", -1e4, "stiffness = -10000 is out of range"),
        ("force_constant", 0.0, "force_constant = 0 is out of range"),
        ("coupling_damping", -2.0, "coupling_damping = -2 is out of range"),
        ("motor_damping", -30.0, "motor_damping = -30 is out of range"),
        ("load_damping", -1.0, "load_damping = -1 is out of range"),
        ("coulomb_current", -0.2, "coulomb_current = -0.2 is out of range"),
        ("internal_step", 0.0, "internal_step = 0 is out of range [1e-09, 1]"),
        ("internal_step", -1e-4, "internal_step = -0.0001 is out of range"),
        ("internal_step", 2.0, "internal_step = 2 is out of range [1e-09, 1]"),
        ("friction", 2, "friction = 2 is out of range [0, 1]"),
        ("motor_current", math.nan, "motor_current = nan is not a finite number"),
        ("motor_current", math.inf, "motor_current = inf is not a finite number"),
        ("motor_current", -math.inf, "motor_current = -inf is not a finite number"),
        ("stiffness", math.inf, "stiffness = inf is not a finite number"),
    ],
)
def test_bad_values_are_refused_with_the_variable_and_value(axis_sim, version, name, value, expected):
    s = axis_sim(version, initialise=False)
    status, message = s.refused(lambda: s.set(name, value))
    assert status == ERROR
    assert expected in message
    assert "\n" not in message
    s.initialise()  # the refused value changed nothing, the instance still works
    s.set("motor_current", 0.5)
    s.step(0.01)
    assert s.get("stiffness") == DEFAULTS["stiffness"]


@pytest.mark.parametrize("version", VERSIONS)
def test_fixed_parameter_after_initialisation_is_refused(axis_sim, version):
    s = axis_sim(version)
    status, message = s.refused(lambda: s.set("stiffness", 2e4))
    assert status == ERROR
    assert "cannot set fixed parameter 'stiffness' to 20000 after initialisation (it stays 10000)" in message
    status, message = s.refused(lambda: s.set("load_position", 1.0))
    assert status == ERROR and "'load_position'" in message


@pytest.mark.parametrize("version", VERSIONS)
def test_inconsistent_friction_levels_are_refused_at_initialisation(axis_sim, version):
    s = axis_sim(version, initialise=False, static_current=0.1)
    status, message = s.refused(s.initialise)
    assert status == ERROR
    assert "static_current = 0.1 must be >= coulomb_current = 0.2" in message


@pytest.mark.parametrize("version", VERSIONS)
def test_bad_communication_points_and_steps_are_refused(axis_sim, version):
    s = axis_sim(version)
    s.set("motor_current", 1.0)
    s.step(0.01)
    cases = [
        ((0.5, 0.01), "currentCommunicationPoint = 0.5 is not the current time 0.01"),
        ((0.0, 0.01), "currentCommunicationPoint = 0 is not the current time 0.01"),
        ((0.01, 0.0), "communicationStepSize = 0 must be a finite number > 0"),
        ((0.01, -0.01), "communicationStepSize = -0.01 must be a finite number > 0"),
        ((0.01, math.inf), "communicationStepSize = inf must be a finite number > 0"),
    ]
    for (t, h), expected in cases:
        status, message = s.refused(lambda: s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h))
        assert status == ERROR
        assert expected in message
    before = s.outputs()
    s.step(0.01, current_time=0.01)  # refusals left the state alone
    assert s.get("time") == pytest.approx(0.02, abs=1e-15)
    assert s.outputs() != before


@pytest.mark.parametrize("version", VERSIONS)
def test_corrupt_or_foreign_serialised_state_is_refused(axis_sim, sim, version):
    # a linear-motor state is not a flexible-axis state; the motor is opened first because FMPy's FMI 2.0
    # logger proxy delivers the messages to the instance created last
    motor = sim(version)
    motor_state = motor.fmu.getFMUState()
    motor_blob = motor.fmu.serializeFMUState(motor_state)
    motor.fmu.freeFMUState(motor_state)
    s = axis_sim(version)
    state = s.fmu.getFMUState()
    blob = s.fmu.serializeFMUState(state)
    s.fmu.freeFMUState(state)
    deserialise = s.fmu.deSerializeFMUstate if version == 2 else s.fmu.deserializeFMUState
    status, message = s.refused(lambda: deserialise(blob[:-3]))
    assert status == ERROR and f"expected {len(blob)}" in message
    status, message = s.refused(lambda: deserialise(b"X" * len(blob)))
    assert status == ERROR and "not a format-1 state" in message
    status, message = s.refused(lambda: deserialise(motor_blob))
    assert status == ERROR and "serialised state" in message


@pytest.mark.parametrize("version", VERSIONS)
def test_reset_gives_the_same_trajectory_again(axis_sim, version):
    s = axis_sim(version, initial_position=0.01)
    first = s.run(motion_input(50), 0.01)
    s.fmu.reset()
    assert s.get("initial_position") == 0.0  # reset restores the start values
    s.set("initial_position", 0.01)
    s.time = 0.0
    s.initialise()
    assert s.run(motion_input(50), 0.01) == first


@pytest.mark.parametrize("version", VERSIONS)
def test_logger_reports_initialisation_when_logging_is_on(axis_sim, version):
    s = axis_sim(version, initialise=False)
    s.fmu.setDebugLogging(True, [])
    s.initialise()
    assert any("initialised at t = 0" in m for _, m in s.messages)


@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_state_restored_in_a_new_process_gives_bit_identical_outputs(axis_sim, axis_unzipped, tmp_path, version):
    s = axis_sim(version, initial_position=0.05, internal_step=7e-5)
    s.run(motion_input(57), 0.01)
    state = s.fmu.getFMUState()
    blob = s.fmu.serializeFMUState(state)
    t_saved = s.time
    expected = s.run(motion_input(80, offset=57), 0.01)
    assert any(r[5] for r in expected) and not all(r[5] for r in expected), "the input must stick and slip"
    # and in this process, into the same instance
    s.fmu.setFMUState(state)
    s.time = t_saved
    assert s.run(motion_input(80, offset=57), 0.01) == expected
    s.fmu.freeFMUState(state)

    (tmp_path / "state.bin").write_bytes(blob)
    child = subprocess.run(
        [
            sys.executable,
            str(HERE / "restore_state.py"),
            str(axis_unzipped[version]),
            str(version),
            str(tmp_path / "state.bin"),
            repr(t_saved),
            "flexible_axis",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(HERE)},
    )
    assert child.returncode == 0, child.stderr
    rows = [tuple(row) for row in json.loads(child.stdout)]
    as_hex = [tuple(v.hex() if isinstance(v, float) else v for v in row) for row in expected]
    assert rows == as_hex
