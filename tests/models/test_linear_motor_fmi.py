"""FMI behaviour of both FMUs: validation, standalone simulation, FMI 2.0 = FMI 3.0, FMU state across
processes, reset, and refused values with a message that names the variable and the value."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu
from linear_motor_harness import VERSIONS

ERROR, DISCARD = 3, 2
HERE = Path(__file__).resolve().parent


def stick_slip_input(n: int, offset: int = 0) -> list[float]:
    """Currents that move, stop, stick and reverse the carriage (physical friction)."""
    return [1.2 * math.sin(0.11 * (k + offset)) + 0.25 * math.sin(0.53 * (k + offset)) for k in range(n)]


@pytest.mark.parametrize("version", VERSIONS)
def test_validate_fmu_reports_no_problems(fmus, version):
    assert validate_fmu(str(fmus[version])) == []


@pytest.mark.parametrize("version", VERSIONS)
def test_simulate_fmu_runs_standalone(fmus, version):
    signal = np.array([(0.0, 0.0), (0.2, 1.0), (0.6, -0.5)], dtype=[("time", float), ("u", float)])
    result = fmpy.simulate_fmu(
        str(fmus[version]),
        stop_time=1.0,
        output_interval=0.01,
        input=signal,
        start_values={"friction_model": 1, "initial_position": 0.1},
    )
    assert len(result) == 101
    assert result["time"][-1] == pytest.approx(1.0, abs=1e-12)
    assert result["position"][0] == 0.1
    assert np.all(np.isfinite(result["position"]))
    assert result["position"].max() > 0.11  # moved under u = 1 A
    assert set(result.dtype.names) >= {"position", "velocity", "disturbance", "cogging", "stuck"}
    default = fmpy.simulate_fmu(str(fmus[version]))  # the default experiment alone
    assert default["time"][-1] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("friction", ["off", "physical", "paper"])
def test_fmi2_and_fmi3_give_identical_trajectories(sim, friction):
    currents = stick_slip_input(300)
    rows = {v: sim(v, friction_model=friction, initial_position=0.2).run(currents, 0.01) for v in VERSIONS}
    assert rows[2] == rows[3]  # bit for bit
    if friction == "physical":
        assert any(r[4] for r in rows[2]) and not all(r[4] for r in rows[2]), "the input must stick and slip"
    if friction == "paper":
        assert len({r[2] - r[3] > 0 for r in rows[2]}) == 2, "the input must flip the held direction"


@pytest.mark.parametrize("version", VERSIONS)
def test_start_values_and_names_follow_the_model_description(sim, descriptions, version):
    """The C variable table is generated from the model description: every start value reads back, and
    every refusal names the variable that the description gives that value reference."""
    s = sim(version, initialise=False)
    for v in descriptions[version].modelVariables:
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
        ("mass", 0.0, "mass = 0 is out of range"),
        ("mass", -1.0, "mass = -1 is out of range"),
        ("cogging_period", 0.0, "cogging_period = 0 is out of range"),
        ("cogging_period", -0.03, "cogging_period = -0.03 is out of range"),
        ("internal_step", 0.0, "internal_step = 0 is out of range"),
        ("damping", -92.5, "damping = -92.5 is out of range"),
        ("friction_model", 3, "friction_model = 3 is out of range [0, 2]"),
        ("direction_hysteresis", -1e-3, "direction_hysteresis = -0.001 is out of range"),
        ("u", math.nan, "u = nan is not a finite number"),
        ("u", math.inf, "u = inf is not a finite number"),
        ("u", -math.inf, "u = -inf is not a finite number"),
        ("mass", math.nan, "mass = nan is not a finite number"),
    ],
)
def test_bad_values_are_refused_with_the_variable_and_value(sim, version, name, value, expected):
    s = sim(version, initialise=False)
    status, message = s.refused(lambda: s.set(name, value))
    assert status == ERROR
    assert expected in message
    assert "\n" not in message
    s.initialise()  # the refused value changed nothing, the instance still works
    s.set("u", 0.5)
    s.step(0.01)
    assert s.get("mass") == 5.0


@pytest.mark.parametrize("version", VERSIONS)
def test_fixed_parameter_after_initialisation_is_refused(sim, version):
    s = sim(version)
    status, message = s.refused(lambda: s.set("mass", 6.0))
    assert status == ERROR
    assert "cannot set fixed parameter 'mass' to 6 after initialisation (it stays 5)" in message
    status, message = s.refused(lambda: s.set("position", 1.0))
    assert status == ERROR and "'position'" in message


@pytest.mark.parametrize("version", VERSIONS)
def test_inconsistent_friction_levels_are_refused_at_initialisation(sim, version):
    s = sim(version, initialise=False, static_current=0.2)
    status, message = s.refused(s.initialise)
    assert status == ERROR
    assert "static_current = 0.2" in message and "coulomb_current = 0.3" in message


@pytest.mark.parametrize("version", VERSIONS)
def test_bad_communication_points_and_steps_are_refused(sim, version):
    s = sim(version)
    s.set("u", 1.0)
    s.step(0.01)
    cases = [
        ((0.5, 0.01), "currentCommunicationPoint = 0.5 is not the current time 0.01"),
        ((0.0, 0.01), "currentCommunicationPoint = 0 is not the current time 0.01"),
        ((0.01, 0.0), "communicationStepSize = 0 must be a finite number > 0"),
        ((0.01, -0.01), "communicationStepSize = -0.01 must be a finite number > 0"),
        ((0.01, math.nan), "communicationStepSize = nan must be a finite number > 0"),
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
def test_corrupt_serialised_state_is_refused(sim, version):
    s = sim(version)
    state = s.fmu.getFMUState()
    blob = s.fmu.serializeFMUState(state)
    deserialise = s.fmu.deSerializeFMUstate if version == 2 else s.fmu.deserializeFMUState
    status, message = s.refused(lambda: deserialise(blob[:-3]))
    assert status == ERROR and f"expected {len(blob)}" in message
    status, message = s.refused(lambda: deserialise(b"X" * len(blob)))
    assert status == ERROR and "not a format-1 state" in message
    s.fmu.freeFMUState(state)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("friction", ["physical", "paper"])
def test_reset_gives_the_same_trajectory_again(sim, version, friction):
    s = sim(version, friction_model=friction, initial_position=0.01)
    first = s.run(stick_slip_input(50), 0.01)
    s.fmu.reset()
    assert s.get("initial_position") == 0.0  # reset restores the start values
    s.set("friction_model", friction)
    s.set("initial_position", 0.01)
    s.time = 0.0
    s.initialise()
    assert s.run(stick_slip_input(50), 0.01) == first


@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_state_restored_in_a_new_process_gives_bit_identical_outputs(
    sim, unzipped, descriptions, tmp_path, version
):
    s = sim(version, friction_model="physical", initial_position=0.05, internal_step=7e-5)
    s.run(stick_slip_input(57), 0.01)
    state = s.fmu.getFMUState()
    blob = s.fmu.serializeFMUState(state)
    t_saved = s.time
    expected = s.run(stick_slip_input(80, offset=57), 0.01)
    # and in this process, into the same instance
    s.fmu.setFMUState(state)
    s.time = t_saved
    assert s.run(stick_slip_input(80, offset=57), 0.01) == expected
    s.fmu.freeFMUState(state)

    (tmp_path / "state.bin").write_bytes(blob)
    child = subprocess.run(
        [
            sys.executable,
            str(HERE / "restore_state.py"),
            str(unzipped[version]),
            str(version),
            str(tmp_path / "state.bin"),
            repr(t_saved),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(HERE)},
    )
    assert child.returncode == 0, child.stderr
    rows = [tuple(row) for row in json.loads(child.stdout)]
    as_hex = [tuple(v.hex() if isinstance(v, float) else v for v in row) for row in expected]
    assert rows == [tuple(r) for r in as_hex]
