"""The controller FMU (`cosim export`) against the Python controller, in closed loop with the real
plant FMUs: the same N and K* at every sample and currents within 1e-9 A; FMI 2.0 and 3.0 bitwise
equal; fmpy's validation; the errors of a mismatched FMU or a failing step."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from export_fmu_builds import controller_fmu, scenario
from fmpy.validation import validate_fmu

from cosim import master
from cosim.controller_fmu import ControllerFmu, ControllerFmuError, read_info
from cosim.fmu_archive import FmuFileError

CURRENT_TOLERANCE = 1e-9  # A
SHORT = ("moves.0.motion_time=0.2",)  # below the 0.36 s the paper's axis needs: time-optimal, |u| at 3 A


@pytest.mark.parametrize("version", [2, 3])
def test_controller_fmu_passes_fmpy_validation(version):
    path = controller_fmu("paper", "offset-free-eompc", version)
    assert validate_fmu(str(path)) == []
    info = read_info(path)
    assert (info.kind, info.scenario, info.dt, info.n_min, info.n_max, info.nd, info.fmi_version) == (
        "offset-free-eompc",
        "paper",
        0.01,
        6,
        80,
        1,
        version,
    )


def _closed_loop(name: str, kind: str, version: int, sets: tuple[str, ...] = ()):
    s = scenario(name, sets)
    python = master.run(s, kind=kind, logs=[])
    # the moves are the controller FMU's inputs: the scenario's export runs other moves unchanged
    exported = master.run(s, controller_fmu=controller_fmu(name, kind, version), logs=[])
    return python, exported


def _same_plan_choices(python, exported) -> None:
    a, b = python.arrays, exported.arrays
    assert np.array_equal(a["horizon"], b["horizon"]), "N differs"
    assert np.array_equal(a["k_star"], b["k_star"]), "K* differs"
    assert np.max(np.abs(a["current"] - b["current"])) <= CURRENT_TOLERANCE
    assert np.max(np.abs(a["position_true"] - b["position_true"])) <= 1e-9


# each (scenario, kind) once, the FMI versions alternating: both run every plant
CASES = [
    ("paper", "offset-free-eompc", 3),
    ("paper", "eompc", 2),
    ("motor", "offset-free-eompc", 2),
    ("motor", "eompc", 3),
    ("flexible", "offset-free-eompc", 3),
    ("flexible", "eompc", 2),
]


@pytest.mark.parametrize(("name", "kind", "version"), CASES)
def test_controller_fmu_closed_loop_is_the_python_controller(name, kind, version):
    python, exported = _closed_loop(name, kind, version)
    _same_plan_choices(python, exported)
    assert exported.summary.controller == kind
    assert exported.summary.controller_fmu == str(controller_fmu(name, kind, version))
    assert python.summary.controller_fmu is None
    assert exported.summary.steps == python.summary.steps == 250
    if kind == "eompc":
        assert np.all(np.isnan(exported.arrays["disturbance_estimate"]))
    else:
        d_py, d_fmu = python.arrays["disturbance_estimate"], exported.arrays["disturbance_estimate"]
        assert np.max(np.abs(d_py - d_fmu)) <= 1e-9


@pytest.mark.parametrize(("name", "kind", "version"), [("paper", "offset-free-eompc", 2), ("motor", "eompc", 3)])
def test_time_optimal_move_with_the_current_at_its_bound_is_the_python_controller(name, kind, version):
    python, exported = _closed_loop(name, kind, version, SHORT)
    move = python.summary.moves[0]
    assert move.time_optimal and move.planned_motion_time_s > 0.2 + 0.1  # the request was too short
    assert np.sum(np.abs(np.abs(python.arrays["current"]) - 3.0) < 1e-9) >= 20  # u_max = 3 A active
    _same_plan_choices(python, exported)
    assert exported.summary.moves[0].time_optimal


def test_fmi2_and_fmi3_controller_fmus_give_bitwise_equal_runs():
    s = scenario("paper")
    runs = [master.run(s, controller_fmu=controller_fmu("paper", "offset-free-eompc", v), logs=[]) for v in (2, 3)]
    for name, values in runs[0].arrays.items():
        if name != "controller_time_s":
            assert np.array_equal(values, runs[1].arrays[name], equal_nan=True), name


def test_controller_fmu_plan_has_n_max_currents_and_n_max_plus_one_positions():
    info = read_info(controller_fmu("paper", "offset-free-eompc", 2))
    with ControllerFmu(info) as ctrl:
        ctrl.start(0.0, 0.2, 0.6, 1)  # a move request seen in initialization mode, at t = 0: K* = 60
        step = ctrl.stepper(info.dt)
        step(0.0, 0.0, 1, 0.2, 0.6)  # sample 0 was computed at initialization: this reads its outputs
        u_plan, y_plan = ctrl.plan()
        assert (u_plan.size, y_plan.size) == (80, 81)
        assert ctrl.ints[0] == 60 and ctrl.ints[1] == 60 and ctrl.ints[2] == 0  # N, K*, optimal
        assert abs(u_plan[0] - ctrl.reals[0]) <= 1e-12  # the current applied is u_0 of the plan
        assert abs(y_plan[60] - 0.2) <= 1e-6  # at rest on the target at N = 60


def test_a_step_size_that_is_not_the_sample_time_is_a_one_line_error():
    info = read_info(controller_fmu("paper", "offset-free-eompc", 3))
    with ControllerFmu(info) as ctrl:
        ctrl.start(0.0, 0.0, 0.0, 0)
        step = ctrl.stepper(0.007)
        with pytest.raises(ControllerFmuError) as error:
            step(0.0, 0.0, 0, 0.0, 0.0)
    message = str(error.value)
    assert "\n" not in message
    assert "fmi3DoStep returned ERROR at t = 0 s" in message
    assert "the step size must be the controller's sample time 0.01 s or a whole fraction of it" in message


def test_a_failing_controller_fmu_ends_the_run_with_one_line_and_keeps_the_logs(tmp_path):
    s = scenario("paper", ("settle_before=0",))  # failing in the hold: test_start_hold.py
    prepared = master.prepare(s, controller_fmu=controller_fmu("paper", "eompc", 2), logs=["mcap"], out=tmp_path)
    wrong = dataclasses.replace(prepared, controller=dataclasses.replace(prepared.controller, dt=0.02))
    outcome = master.execute(wrong)
    summary = outcome.summary
    assert summary.status == "failed" and summary.steps == 0
    assert summary.error.startswith("controller FMU paper_eompc_fmi2.fmu: fmi2DoStep returned ERROR at t = 0 s")
    assert "\n" not in summary.error
    assert Path(summary.logs["mcap"]).is_file() and Path(summary.logs["summary"]).is_file()


def test_a_controller_fmu_of_another_sample_time_or_n_min_is_refused_before_the_run():
    path = controller_fmu("paper", "offset-free-eompc", 2)
    with pytest.raises(FmuFileError, match=r"samples at dt = 0\.01 s but scenario paper samples at dt = 0\.005 s"):
        master.prepare(scenario("paper", ("controller.model.dt=0.005",)), controller_fmu=path)
    with pytest.raises(FmuFileError, match="exported with N_min = 6 but scenario paper has controller.n_min = 8"):
        master.prepare(scenario("paper", ("controller.n_min=8",)), controller_fmu=path)
    with pytest.raises(FmuFileError, match="--controller eompc: paper_offset-free-eompc_fmi2.fmu is the offset-free"):
        master.prepare(scenario("paper"), kind="eompc", controller_fmu=path)


def test_a_plant_fmu_is_not_a_controller_fmu():
    import models

    plant = models.ensure_fmu("linear_motor", 2)
    with pytest.raises(FmuFileError, match="linear_motor.fmu is not a controller FMU of `cosim export`"):
        read_info(plant)


def test_a_controller_of_two_inputs_or_outputs_is_refused_in_one_line(tmp_path):
    from export_fmu_builds import exported

    from cosim.export.fmu import build_controller_fmu
    from models.errors import BuildError

    mimo = dataclasses.replace(exported("paper", "eompc"), m=2)
    with pytest.raises(BuildError) as error:
        build_controller_fmu(mimo, 2, tmp_path / "mimo.fmu")
    assert str(error.value) == (
        "the controller FMU is single-input single-output: expected m = p = 1 but the eompc controller of paper "
        "has m = 2, p = 1"
    )
    assert not list(tmp_path.iterdir())


def test_a_controller_fmu_run_writes_the_logs_of_a_python_run(tmp_path):
    from cosim.recorders import read_mcap, read_mcap_summary, read_rrd

    s = scenario("paper")
    fmu = controller_fmu("paper", "offset-free-eompc", 3)
    python = master.run(s, logs=["rrd", "mcap"], out=tmp_path / "python")
    exported = master.run(s, controller_fmu=fmu, logs=["rrd", "mcap"], out=tmp_path / "fmu")
    for read, kind in ((read_mcap, "mcap"), (read_rrd, "rrd")):
        a, b = read(Path(python.summary.logs[kind])), read(Path(exported.summary.logs[kind]))
        assert set(a) == set(b)
        for name in set(a) - {"solve_time_s"}:
            assert a[name].shape == b[name].shape == (250,), (kind, name)
            assert np.allclose(a[name], b[name], rtol=0, atol=1e-9, equal_nan=True), (kind, name)
    logged = read_mcap_summary(Path(exported.summary.logs["mcap"]))
    assert logged["summary"]["controller_fmu"] == str(fmu) and logged["error"] is None


def test_the_logged_status_texts_are_the_c_steps_own():
    from export_fmu_builds import exported

    from cosim.controller_fmu import STATUS_TEXT
    from cosim.export.binding import CStep

    step = CStep(exported("paper", "eompc"))
    try:
        assert {s: step.status_text(s) for s in range(-3, 7)} == STATUS_TEXT
    finally:
        step.close()


def test_an_actuation_delay_delays_the_controller_fmu_current_as_the_python_one():
    s = scenario("paper", ("settle_before=0",))  # u_0 over two samples; with the hold: test_start_hold.py
    python = master.run(s, logs=[], actuation_delay=1)
    exported = master.run(s, controller_fmu=controller_fmu("paper", "offset-free-eompc", 2), logs=[], actuation_delay=1)
    _same_plan_choices(python, exported)
    b = exported.arrays
    assert b["current"][0] == b["current_computed"][0] and np.array_equal(b["current"][1:], b["current_computed"][:-1])
    assert np.max(np.abs(python.arrays["current_computed"] - b["current_computed"])) <= CURRENT_TOLERANCE
    assert exported.summary.actuation_delay == 1
