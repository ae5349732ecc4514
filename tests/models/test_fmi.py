"""FMI behaviour of every plant's FMUs: validation, standalone simulation, FMI 2.0 = FMI 3.0, FMU state
across processes, reset, logging, and refused values with a message that names the variable and the value.
What differs between the plants (inputs, parameters, messages) is in the tables below."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from functools import partial
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu
from fmu_harness import VERSIONS
from plants import HARNESSES, PLANTS

ERROR = 3
HERE = Path(__file__).resolve().parent

# plant -> (input signal for simulate_fmu, start values, the output that must move, to above this value)
STANDALONE = {
    "linear_motor": ([(0.0, 0.0), (0.2, 1.0), (0.6, -0.5)], {"friction_model": 1, "initial_position": 0.1}, 0.11),
    "flexible_axis": (
        [(0.0, 0.0), (0.1, 1.0), (0.35, -0.8), (0.6, 0.0)],
        {"friction": 1, "initial_position": 0.1},
        0.12,
    ),
}
# plant -> (parameter, its start value), left alone by every refused value
KEPT_PARAMETER = {"linear_motor": ("mass", 5.0), "flexible_axis": ("stiffness", 1.0e4)}
BAD_VALUES = [
    ("linear_motor", "mass", 0.0, "mass = 0 is out of range"),
    ("linear_motor", "mass", -1.0, "mass = -1 is out of range"),
    ("linear_motor", "cogging_period", 0.0, "cogging_period = 0 is out of range"),
    ("linear_motor", "cogging_period", -0.03, "cogging_period = -0.03 is out of range"),
    ("linear_motor", "internal_step", 0.0, "internal_step = 0 is out of range"),
    ("linear_motor", "damping", -92.5, "damping = -92.5 is out of range"),
    ("linear_motor", "friction_model", 3, "friction_model = 3 is out of range [0, 2]"),
    ("linear_motor", "direction_hysteresis", -1e-3, "direction_hysteresis = -0.001 is out of range"),
    ("linear_motor", "u", math.nan, "u = nan is not a finite number"),
    ("linear_motor", "u", math.inf, "u = inf is not a finite number"),
    ("linear_motor", "u", -math.inf, "u = -inf is not a finite number"),
    ("linear_motor", "mass", math.nan, "mass = nan is not a finite number"),
    ("flexible_axis", "motor_mass", 0.0, "motor_mass = 0 is out of range"),
    ("flexible_axis", "motor_mass", -3.0, "motor_mass = -3 is out of range"),
    ("flexible_axis", "load_mass", 0.0, "load_mass = 0 is out of range"),
    ("flexible_axis", "stiffness", 0.0, "stiffness = 0 is out of range"),
    ("flexible_axis", "stiffness", -1e4, "stiffness = -10000 is out of range"),
    ("flexible_axis", "force_constant", 0.0, "force_constant = 0 is out of range"),
    ("flexible_axis", "coupling_damping", -2.0, "coupling_damping = -2 is out of range"),
    ("flexible_axis", "motor_damping", -30.0, "motor_damping = -30 is out of range"),
    ("flexible_axis", "load_damping", -1.0, "load_damping = -1 is out of range"),
    ("flexible_axis", "coulomb_current", -0.2, "coulomb_current = -0.2 is out of range"),
    ("flexible_axis", "internal_step", 0.0, "internal_step = 0 is out of range [1e-09, 1]"),
    ("flexible_axis", "internal_step", -1e-4, "internal_step = -0.0001 is out of range"),
    ("flexible_axis", "internal_step", 2.0, "internal_step = 2 is out of range [1e-09, 1]"),
    ("flexible_axis", "friction", 2, "friction = 2 is out of range [0, 1]"),
    ("flexible_axis", "motor_current", math.nan, "motor_current = nan is not a finite number"),
    ("flexible_axis", "motor_current", math.inf, "motor_current = inf is not a finite number"),
    ("flexible_axis", "motor_current", -math.inf, "motor_current = -inf is not a finite number"),
    ("flexible_axis", "stiffness", math.inf, "stiffness = inf is not a finite number"),
]
# plant -> (a fixed parameter, a new value, the refusal after initialisation)
FIXED = {
    "linear_motor": ("mass", 6.0, "cannot set fixed parameter 'mass' to 6 after initialisation (it stays 5)"),
    "flexible_axis": (
        "stiffness",
        2e4,
        "cannot set fixed parameter 'stiffness' to 20000 after initialisation (it stays 10000)",
    ),
}
# plant -> (a static_current below the Coulomb level, the refusal at initialisation)
INCONSISTENT_FRICTION = {
    "linear_motor": (0.2, "static_current = 0.2 must be >= coulomb_current = 0.3 for friction_model 'physical'"),
    "flexible_axis": (0.1, "static_current = 0.1 must be >= coulomb_current = 0.2 for friction 'physical'"),
}
# (plant, friction model) pairs, and the parameters of the runs that are compared or restored
FRICTION_MODELS = [
    ("linear_motor", "off"),
    ("linear_motor", "physical"),
    ("linear_motor", "paper"),
    ("flexible_axis", "off"),
    ("flexible_axis", "physical"),
]
RESET_RUNS = [
    ("linear_motor", {"friction_model": "physical"}),
    ("linear_motor", {"friction_model": "paper"}),
    ("flexible_axis", {}),
]
RESTORED_RUNS = {"linear_motor": {"friction_model": "physical"}, "flexible_axis": {}}


def stuck(plant: str, rows: list[tuple]) -> list:
    """The `stuck` output of each row."""
    column = HARNESSES[plant].OUTPUTS.index("stuck")
    return [r[column] for r in rows]


def sticks_and_slips(plant: str, rows: list[tuple]) -> bool:
    flags = stuck(plant, rows)
    return any(flags) and not all(flags)


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_validate_fmu_reports_no_problems(plant_files, plant, version):
    assert validate_fmu(str(plant_files(plant).fmus[version])) == []


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_simulate_fmu_runs_standalone(plant_files, plant, version):
    harness = HARNESSES[plant]
    points, start_values, moved = STANDALONE[plant]
    signal = np.array(points, dtype=[("time", float), (harness.INPUT, float)])
    fmu = str(plant_files(plant).fmus[version])
    result = fmpy.simulate_fmu(fmu, stop_time=1.0, output_interval=0.01, input=signal, start_values=start_values)
    position = result[harness.OUTPUTS[0]]
    assert len(result) == 101
    assert result["time"][-1] == pytest.approx(1.0, abs=1e-12)
    assert position[0] == 0.1
    assert np.all(np.isfinite(position))
    assert position.max() > moved  # moved under 1 A
    assert set(result.dtype.names) >= set(harness.OUTPUTS)
    default = fmpy.simulate_fmu(fmu)  # the default experiment alone
    assert default["time"][-1] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(("plant", "friction"), FRICTION_MODELS)
def test_fmi2_and_fmi3_give_identical_trajectories(open_sim, plant, friction):
    harness = HARNESSES[plant]
    currents = harness.motion_input(300)
    parameters = {harness.FRICTION: friction, "initial_position": 0.2}
    rows = {v: open_sim(plant, v, **parameters).run(currents, 0.01) for v in VERSIONS}
    assert rows[2] == rows[3]  # bit for bit
    if friction == "physical":
        assert sticks_and_slips(plant, rows[2]), "the input must stick and slip"
    if friction == "paper":
        assert len({r[2] - r[3] > 0 for r in rows[2]}) == 2, "the input must flip the held direction"


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_start_values_and_names_follow_the_model_description(open_sim, plant_files, plant, version):
    """The C variable table is generated from the model description: every start value reads back, and
    every refusal names the variable that the description gives that value reference."""
    s = open_sim(plant, version, initialise=False)
    for v in plant_files(plant).descriptions[version].modelVariables:
        if v.start is not None:
            assert s.get(v.name) == pytest.approx(float(v.start), abs=0.0), v.name
        bad = 99 if v.type in ("Enumeration", "Integer") else (True if v.type == "Boolean" else math.nan)
        status, message = s.refused(partial(s.set, v.name, bad))
        assert status == ERROR
        assert v.name in message, (v.name, message)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize(("plant", "name", "value", "expected"), BAD_VALUES)
def test_bad_values_are_refused_with_the_variable_and_value(open_sim, version, plant, name, value, expected):
    s = open_sim(plant, version, initialise=False)
    status, message = s.refused(lambda: s.set(name, value))
    assert status == ERROR
    assert expected in message
    assert "\n" not in message
    s.initialise()  # the refused value changed nothing, the instance still works
    s.set(HARNESSES[plant].INPUT, 0.5)
    s.step(0.01)
    kept, start = KEPT_PARAMETER[plant]
    assert s.get(kept) == start


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_fixed_parameter_after_initialisation_is_refused(open_sim, plant, version):
    s = open_sim(plant, version)
    name, value, expected = FIXED[plant]
    status, message = s.refused(lambda: s.set(name, value))
    assert status == ERROR
    assert expected in message
    output = HARNESSES[plant].OUTPUTS[0]
    status, message = s.refused(lambda: s.set(output, 1.0))
    assert status == ERROR and f"'{output}'" in message


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_inconsistent_friction_levels_are_refused_at_initialisation(open_sim, plant, version):
    static, expected = INCONSISTENT_FRICTION[plant]
    s = open_sim(plant, version, initialise=False, static_current=static)
    status, message = s.refused(s.initialise)
    assert status == ERROR
    assert expected in message


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_bad_communication_points_and_steps_are_refused(open_sim, plant, version):
    s = open_sim(plant, version)
    s.set(HARNESSES[plant].INPUT, 1.0)
    s.step(0.01)
    cases = [
        ((0.5, 0.01), "currentCommunicationPoint = 0.5 is not the current time 0.01"),
        ((0.0, 0.01), "currentCommunicationPoint = 0 is not the current time 0.01"),
        ((0.01, 0.0), "communicationStepSize = 0 must be a finite number > 0"),
        ((0.01, -0.01), "communicationStepSize = -0.01 must be a finite number > 0"),
        ((0.01, math.nan), "communicationStepSize = nan must be a finite number > 0"),
        ((0.01, math.inf), "communicationStepSize = inf must be a finite number > 0"),
    ]
    for (t, h), expected in cases:
        status, message = s.refused(partial(s.fmu.doStep, currentCommunicationPoint=t, communicationStepSize=h))
        assert status == ERROR
        assert expected in message
    before = s.outputs()
    s.step(0.01, current_time=0.01)  # refusals left the state alone
    assert s.get("time") == pytest.approx(0.02, abs=1e-15)
    assert s.outputs() != before


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_corrupt_or_foreign_serialised_state_is_refused(open_sim, plant, version):
    # the other plant's state is not this plant's; the other is opened first because FMPy's FMI 2.0
    # logger proxy delivers the messages to the instance created last
    (other,) = (p for p in PLANTS if p != plant)
    foreign = open_sim(other, version)
    foreign_state = foreign.fmu.getFMUState()
    foreign_blob = foreign.fmu.serializeFMUState(foreign_state)
    foreign.fmu.freeFMUState(foreign_state)
    s = open_sim(plant, version)
    state = s.fmu.getFMUState()
    blob = s.fmu.serializeFMUState(state)
    s.fmu.freeFMUState(state)
    deserialise = s.fmu.deSerializeFMUstate if version == 2 else s.fmu.deserializeFMUState
    status, message = s.refused(lambda: deserialise(blob[:-3]))
    assert status == ERROR and f"expected {len(blob)}" in message
    status, message = s.refused(lambda: deserialise(b"X" * len(blob)))
    assert status == ERROR and "not a format-1 state" in message
    status, message = s.refused(lambda: deserialise(foreign_blob))
    assert status == ERROR and "serialised state" in message


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize(("plant", "parameters"), RESET_RUNS)
def test_reset_gives_the_same_trajectory_again(open_sim, version, plant, parameters):
    currents = HARNESSES[plant].motion_input(50)
    s = open_sim(plant, version, initial_position=0.01, **parameters)
    first = s.run(currents, 0.01)
    s.fmu.reset()
    assert s.get("initial_position") == 0.0  # reset restores the start values
    for name, value in {**parameters, "initial_position": 0.01}.items():
        s.set(name, value)
    s.time = 0.0
    s.initialise()
    assert s.run(currents, 0.01) == first


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_logger_reports_initialisation_when_logging_is_on(open_sim, plant, version):
    s = open_sim(plant, version, initialise=False)
    s.fmu.setDebugLogging(True, [])
    s.initialise()
    assert any("initialised at t = 0" in m for _, m in s.messages)


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_state_restored_in_a_new_process_gives_bit_identical_outputs(
    open_sim, plant_files, tmp_path, plant, version
):
    motion_input = HARNESSES[plant].motion_input
    s = open_sim(plant, version, initial_position=0.05, internal_step=7e-5, **RESTORED_RUNS[plant])
    s.run(motion_input(57), 0.01)
    state = s.fmu.getFMUState()
    blob = s.fmu.serializeFMUState(state)
    t_saved = s.time
    expected = s.run(motion_input(80, offset=57), 0.01)
    assert sticks_and_slips(plant, expected), "the input must stick and slip"
    # and in this process, into the same instance
    s.fmu.setFMUState(state)
    s.time = t_saved
    assert s.run(motion_input(80, offset=57), 0.01) == expected
    s.fmu.freeFMUState(state)

    (tmp_path / "state.bin").write_bytes(blob)
    unzipped = plant_files(plant).unzipped[version]
    child = subprocess.run(
        [sys.executable, str(HERE / "restore_state.py"), str(unzipped), str(version), str(tmp_path / "state.bin")]
        + [repr(t_saved), plant],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(HERE)},
    )
    assert child.returncode == 0, child.stderr
    rows = [tuple(row) for row in json.loads(child.stdout)]
    as_hex = [tuple(v.hex() if isinstance(v, float) else v for v in row) for row in expected]
    assert rows == as_hex
