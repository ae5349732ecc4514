"""The C loop of `cosim run --controller-fmu` without logs (cosim/cloop.py) against the Python loop
(COSIM_LOOP=python), with the real plant and controller FMUs: the same arrays bit for bit (but the
controller's time) and the same summary on paper, motor and flexible, FMI 2.0 and 3.0, with an
actuation delay and with the current at its bound; the same one-line errors at a failing controller
or plant FMU; a crash named with its time; a stop signal ending a run without logs cleanly."""

from __future__ import annotations

import dataclasses
import math
import os
import shlex
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from crash.build import CRASH_MASS, CRASH_TIME, build_crashing_fmu
from export_fmu_builds import controller_fmu, scenario
from faults import Cosim, one_error_line

import models
from cosim import cloop, master
from models import build

TIMING = ("controller_time_s", "real_time_factor", "wall_time_s")  # the summary's fields that are times
ERROR_MASS = 4.323  # the plant copy below fails its step from CRASH_TIME with this mass
NAN_MASS = 4.324  # and gives a NaN position once the carriage has passed 0.1 m with this one
_FAULTY_PLANT = f"""
#include <math.h>
#include "plant_instance.h"
Status __real_instance_do_step(Instance *inst, const char *function, double current_time, double step);
void __real_model_update_outputs(ModelData *m);
/* Test only: the step from t = {CRASH_TIME} with mass = {ERROR_MASS} is asked with the step size -1,
 * which the real step refuses (FMI error status, a logger message): a plant failing mid-run. */
Status __wrap_instance_do_step(Instance *inst, const char *function, double current_time, double step) {{
    if (inst->now.data.mass == {ERROR_MASS} && current_time >= {CRASH_TIME} - 1e-9) step = -1.0;
    return __real_instance_do_step(inst, function, current_time, step);
}}
/* with mass = {NAN_MASS} the position output is NaN beyond 0.1 m */
void __wrap_model_update_outputs(ModelData *m) {{
    __real_model_update_outputs(m);
    if (m->mass == {NAN_MASS} && m->position > 0.1) m->position = NAN;
}}
"""


def run_both(monkeypatch, s, path: Path, **options) -> tuple[master.RunResult, master.RunResult]:
    """The run through the Python loop and through the C loop (it ran: `cloop.calls` grew)."""
    monkeypatch.setenv("COSIM_LOOP", "python")
    calls = cloop.calls
    python = master.run(s, controller_fmu=path, logs=[], **options)
    assert cloop.calls == calls
    monkeypatch.setenv("COSIM_LOOP", "c")
    c = master.run(s, controller_fmu=path, logs=[], **options)
    assert cloop.calls > calls, "the C loop did not run"
    return python, c


def assert_same_runs(python: master.RunResult, c: master.RunResult) -> None:
    for name, values in python.arrays.items():
        if name != "controller_time_s":
            assert np.array_equal(values, c.arrays[name], equal_nan=True), name
    a, b = python.summary.to_dict(), c.summary.to_dict()
    assert a.keys() == b.keys()
    assert {k: v for k, v in a.items() if k not in TIMING} == {k: v for k, v in b.items() if k not in TIMING}
    assert np.all(c.arrays["controller_time_s"] > 0.0)


# every scenario with both FMI versions, both kinds; these FMUs are those of test_export_fmu.py
CASES = [
    ("paper", "offset-free-eompc", 2),
    ("paper", "offset-free-eompc", 3),
    ("paper", "eompc", 2),
    ("motor", "offset-free-eompc", 2),
    ("motor", "eompc", 3),
    ("flexible", "offset-free-eompc", 3),
    ("flexible", "eompc", 2),
]


@pytest.mark.parametrize(("name", "kind", "version"), CASES)
def test_the_c_loop_is_the_python_loop(monkeypatch, name, kind, version):
    python, c = run_both(monkeypatch, scenario(name), controller_fmu(name, kind, version))
    assert_same_runs(python, c)
    assert c.summary.steps == 250 and c.summary.status == "ok"


@pytest.mark.parametrize("hold", [1.0, 0.0], ids=["hold", "no-hold"])
def test_the_c_loop_is_the_python_loop_with_the_current_at_its_bound_and_an_actuation_delay(monkeypatch, hold):
    """paper's 1 s hold before t = 0 leaves the delay's currents in flight; without it u_0 fills them."""
    s = scenario("paper", ("moves.0.motion_time=0.2", f"settle_before={hold}"))  # time-optimal: |u| at 3 A
    path = controller_fmu("paper", "offset-free-eompc", 2)
    for delay in (0, 1, 3):
        python, c = run_both(monkeypatch, s, path, actuation_delay=delay)
        assert_same_runs(python, c)
        assert np.sum(np.abs(np.abs(c.arrays["current"]) - 3.0) < 1e-9) >= 20
        computed, applied = c.arrays["current_computed"], c.arrays["current"]
        assert np.array_equal(applied[delay:], computed[: computed.size - delay])
        if delay and not hold:
            assert np.all(applied[:delay] == computed[0])


def test_with_logs_pacing_or_arrays_it_cannot_take_the_python_loop_runs(tmp_path):
    path = controller_fmu("paper", "offset-free-eompc", 3)
    calls = cloop.calls
    master.run(scenario("paper", ("duration=0.5",)), controller_fmu=path, logs=["mcap"], out=tmp_path / "run")
    master.run(scenario("paper", ("duration=0.2",)), controller_fmu=path, logs=[], realtime=100.0)
    prepared = master.prepare(scenario("paper", ("duration=0.5",)), controller_fmu=path, logs=[])
    strided = {name: np.full(2 * a.size, np.nan)[::2] for name, a in prepared.arrays.items()}  # not for C
    assert master.execute(dataclasses.replace(prepared, arrays=strided)).summary.status == "ok"
    assert np.all(np.isfinite(strided["current"]))
    assert cloop.calls == calls


def failed_both(monkeypatch, prepared: master.Prepared) -> tuple[master.RunSummary, master.RunSummary]:
    summaries = []
    for loop in ("python", "c"):
        monkeypatch.setenv("COSIM_LOOP", loop)
        copy = dataclasses.replace(prepared, arrays=master.nan_arrays(prepared.noise.size))
        summaries.append(master.execute(copy).summary)
    return summaries[0], summaries[1]


def test_a_failing_controller_step_is_the_python_loops_one_line_error(monkeypatch):
    s = scenario("paper", ("settle_before=0",))  # no hold before t = 0: the first step is the loop's
    prepared = master.prepare(s, controller_fmu=controller_fmu("paper", "eompc", 2), logs=[])
    wrong = dataclasses.replace(prepared, controller=dataclasses.replace(prepared.controller, dt=0.02))
    python, c = failed_both(monkeypatch, wrong)
    assert c.status == "failed" and c.steps == python.steps == 0
    assert c.error == python.error
    assert c.error.startswith("controller FMU paper_eompc_fmi2.fmu: fmi2DoStep returned ERROR at t = 0 s")


@pytest.mark.parametrize("version", [2, 3])
def test_a_nan_measurement_mid_run_is_the_python_loops_one_line_error(monkeypatch, version):
    prepared = master.prepare(
        scenario("paper"), controller_fmu=controller_fmu("paper", "offset-free-eompc", version), logs=[]
    )
    noise = prepared.noise.copy()
    noise[120] = math.nan  # what the controller FMU is given at t = 1.2 s
    python, c = failed_both(monkeypatch, dataclasses.replace(prepared, noise=noise))
    assert c.status == "failed" and c.steps == python.steps == 120
    assert c.error == python.error and "\n" not in c.error
    assert c.error.startswith(f"controller FMU paper_offset-free-eompc_fmi{version}.fmu: fmi{version}")
    assert "at t = 1.2 s" in c.error


@pytest.fixture(scope="module")
def faulty_plant(tmp_path_factory) -> Path:
    """A copy of the linear motor FMU (FMI 2.0) whose step from CRASH_TIME fails when mass = ERROR_MASS
    and whose position is NaN beyond 0.1 m when mass = NAN_MASS (the shipped sources and _FAULTY_PLANT)."""
    folder = tmp_path_factory.mktemp("faulty-plant")
    wrapper = folder / "faulty_plant.c"
    wrapper.write_text(_FAULTY_PLANT)
    old = os.environ.get("CC")
    wraps = ["-Wl,--wrap=instance_do_step", "-Wl,--wrap=model_update_outputs"]
    os.environ["CC"] = shlex.join([*build.find_compiler(), *wraps, str(wrapper)])
    try:
        return build.build_fmu("linear_motor", 2, folder / "fmus")
    finally:
        if old is None:
            os.environ.pop("CC", None)
        else:
            os.environ["CC"] = old


def test_a_plant_failing_mid_run_is_the_python_loops_one_line_error(monkeypatch, faulty_plant):
    s = scenario("paper", (f"plant.parameters.mass={ERROR_MASS}", "duration=5"))
    path = controller_fmu("paper", "offset-free-eompc", 3)
    prepared = master.prepare(s, controller_fmu=path, fmu=faulty_plant, logs=[])
    python, c = failed_both(monkeypatch, prepared)
    assert c.status == "failed" and c.steps == python.steps == round(CRASH_TIME / 0.01) + 1
    assert c.error == python.error and "\n" not in c.error
    assert c.error.startswith(f"fmi2DoStep returned ERROR at t = {CRASH_TIME:g} s: ")
    assert "communicationStepSize = -1 must be a finite number > 0" in c.error


def test_a_nan_position_of_the_plant_is_the_python_loops_one_line_error(monkeypatch, faulty_plant):
    s = scenario("paper", (f"plant.parameters.mass={NAN_MASS}",))
    prepared = master.prepare(s, controller_fmu=controller_fmu("paper", "eompc", 2), fmu=faulty_plant, logs=[])
    python, c = failed_both(monkeypatch, prepared)
    assert c.status == "failed" and c.steps == python.steps > 10
    assert c.error == python.error == f"linear_motor.fmu: output 'position' is nan at t = {c.steps * 0.01:g} s"


@pytest.fixture
def cosim(tmp_path):
    models.ensure_fmu("linear_motor", 2)  # built here: the command's stderr is then its error line only
    return Cosim(tmp_path)


def test_a_crashing_plant_in_the_c_loop_is_named_with_the_simulated_time(cosim, tmp_path_factory):
    plant = build_crashing_fmu(tmp_path_factory.mktemp("crashing-fmu"))
    ctrl = controller_fmu("paper", "offset-free-eompc", 2)
    result = cosim.run(
        *("run", "paper", "--fmu", str(plant), "--controller-fmu", str(ctrl), "--no-logs"),
        *("--set", f"plant.parameters.mass={CRASH_MASS}", "--set", "duration=5"),
    )
    assert result.returncode == 1, result.stderr
    error = one_error_line(result.stderr, None)
    when = f"after the sample at t = {CRASH_TIME:g} s"  # every sample the C loop completed is counted
    assert error == f"the FMU {plant.name} or {ctrl.name} crashed the run (SIGSEGV) {when}"
    assert cosim.tmp_left() == []


def _worker_busy(proc: subprocess.Popen[str], timeout: float = 60.0) -> None:
    """Until the supervised child of `proc` (the run) has used 0.5 s of CPU: mid-run, in the loop
    (opening the FMUs takes ~0.1 s)."""
    deadline = time.monotonic() + timeout
    parent = psutil.Process(proc.pid)
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        for child in parent.children():
            try:
                if sum(child.cpu_times()[:2]) > 0.5:
                    return
            except psutil.NoSuchProcess:
                pass
        time.sleep(0.02)
    raise AssertionError("the run did not start")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_signal_ends_a_run_in_the_c_loop_cleanly(cosim, signum):
    ctrl = controller_fmu("paper", "offset-free-eompc", 3)
    # a plant 1000 times as slow (1 us internal steps, ~0.7 ms a sample): 100 s take ~70 s, signalled mid-run
    slow = ("--set", "plant.parameters.internal_step=1e-6", "--set", "duration=100")
    proc = cosim.start("run", "paper", "--controller-fmu", str(ctrl), "--no-logs", *slow)
    _worker_busy(proc)
    sent = time.monotonic()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - sent < 5.0, "the run did not stop soon after the signal"
    assert proc.returncode == 128 + signum, err
    error = one_error_line(err, None)
    name = signal.Signals(signum).name
    assert error.startswith(f"interrupted by {name} at t = ") and error.endswith(" s"), error
    t_stop = float(error.removeprefix(f"interrupted by {name} at t = ").removesuffix(" s"))
    assert 0.0 < t_stop < 100.0
    assert cosim.tmp_left() == []
