"""The servo hold before t = 0 (`settle_before`, cosim.preroll): a controller started on a plant that
already carries a disturbance (the `paper` plant's +0.35 A at rest) servos at the measured start
position before the run, so that the run starts settled. Real FMUs, real controllers."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from export_fmu_builds import controller_fmu

from cosim import master, report
from cosim import scenario as sc
from cosim.recorders import read_mcap, read_mcap_summary, read_rrd, read_rrd_summary
from cosim.session import Session

KINDS = ("offset-free-eompc", "eompc", "offset-free-mpc")
DRIFT_LIMIT_M = 5e-6  # the bound on the motion before the move
REQUEST = 40  # the paper's move is requested at 0.4 s: sample 40
TEN_UM = ("moves.0.target=1e-5",)


def drift(result: master.RunResult) -> float:
    """max |y_true(t) - y_true(0)| for 0 <= t < the move's request time."""
    y = result.arrays["position_true"]
    return float(np.max(np.abs(y[:REQUEST] - y[0])))


@pytest.fixture(scope="module")
def paper_runs() -> dict[str, master.RunResult]:
    return {kind: master.run(sc.load("paper"), kind=kind, logs=[]) for kind in KINDS}


# measured with the 1 s hold (no hold: 614, 1670, 1823 um)
DRIFT_MEASURED_M = {"offset-free-eompc": 0.98e-6, "eompc": 0.46e-6, "offset-free-mpc": 0.90e-6}


@pytest.mark.parametrize("kind", KINDS)
def test_the_paper_run_starts_settled(paper_runs, kind):
    result = paper_runs[kind]
    assert drift(result) < DRIFT_LIMIT_M
    assert drift(result) == pytest.approx(DRIFT_MEASURED_M[kind], abs=0.05e-6)
    s = result.summary
    assert s.settle_before_s == 1.0
    assert s.settle_motion_m is not None and s.settle_motion_m > 100e-6  # the hold did catch a drift


def test_without_the_first_sample_catch_offset_free_mpc_cycles():
    """The controller servoing from d-hat = 0 at the hold's start instead: its catch overshoots back by
    more than the plant's 1 mm direction hysteresis, the friction flips (+0.35 -> -0.25 A) and the
    cycle sustains (measured 4.1 mm of motion before the move after a 1 s hold)."""
    prepared = master.prepare(sc.load("paper"), kind="offset-free-mpc", logs=[])
    assert prepared.hold is not None
    never = replace(prepared, hold=replace(prepared.hold, threshold=float("inf")))  # nothing counts as a push
    result = master.result(never, master.execute(never))
    assert result.summary.settle_disturbance_caught_A is None
    assert drift(result) > 1e-3


def test_the_hold_catches_the_disturbance_at_rest(paper_runs):
    s = paper_runs["offset-free-eompc"].summary
    # the first sample at 0 A moves the carriage 69 um: 0.307 A on the paper model (its C B is the
    # plant's to 14 %); the estimate then converges on the plant to d(0) = 0.35 A + cogging
    assert s.settle_disturbance_caught_A == pytest.approx(0.307, abs=0.01)
    assert s.settle_disturbance_estimate_A == pytest.approx(0.349, abs=0.002)
    eompc = paper_runs["eompc"].summary  # no estimate: servos from the first sample
    assert eompc.settle_disturbance_estimate_A is None and eompc.settle_disturbance_caught_A is None


def test_table_one_energies(paper_runs):
    """Against the energies before the hold (135.07, 140.59, 203.53 A^2): within 2 %; offset-free MPC
    2.7 % less (it no longer spends on flipping the friction at its start)."""
    before = {"offset-free-eompc": 135.07082019867627, "eompc": 140.59216264328228}
    for kind, energy in before.items():
        assert paper_runs[kind].summary.energy_A2 == pytest.approx(energy, rel=0.02), kind
    change = paper_runs["offset-free-mpc"].summary.energy_A2 / 203.52737604573483 - 1
    assert change == pytest.approx(-0.027, abs=0.002)


@pytest.mark.parametrize("kind", ["offset-free-eompc", "offset-free-mpc"])
def test_a_ten_micrometre_move_ends_at_the_noise_level(kind):
    """True RMS over the last 0.5 s: 0.305 um (offset-free EOMPC), 0.189 um (offset-free MPC; without
    the hold a 2 mm limit cycle); noise 0.5 um."""
    s = master.run(sc.load("paper", TEN_UM), kind=kind, logs=[]).summary
    assert s.rms_error_true_m < 0.5e-6
    assert abs(s.moves[0].error_at_arrival_m) < 3e-6


def test_without_the_key_a_run_is_as_before(tmp_path):
    """No `settle_before` in the file is no hold, sample for sample; the hold's noise is drawn after the
    run's, so the run's own noise does not change with it."""
    text = re.sub(r"settle_before = .*\n( +#.*\n)*", "", sc.builtin_text("paper"))
    assert "settle_before" not in text
    without = tmp_path / "no_key.toml"
    without.write_text(text)
    a = master.run(sc.load(without), logs=[])
    b = master.run(sc.load("paper", ["settle_before=0"]), logs=[])
    assert a.summary.settle_before_s == 0.0 and a.summary.settle_motion_m is None
    for name, values in a.arrays.items():
        if name != "controller_time_s":
            np.testing.assert_array_equal(values, b.arrays[name], err_msg=name)
    held = master.prepare(sc.load("paper"), logs=[])
    not_held = master.prepare(sc.load("paper", ["settle_before=0"]), logs=[])
    np.testing.assert_array_equal(held.noise, not_held.noise)
    assert held.hold is not None and held.hold.noise.size == 100 and not_held.hold is None
    assert held.start_time == pytest.approx(-1.0, abs=1e-15)


def test_the_motor_and_flexible_scenarios_have_no_hold():
    for name in ("motor", "flexible"):
        assert sc.load(name).settle_before == 0.0


def test_an_fmi3_plant_holds_as_the_fmi2_one(paper_runs):
    fmi3 = master.run(sc.load("paper", ["plant.fmi_version=3"]), logs=[])
    np.testing.assert_array_equal(fmi3.arrays["position_true"], paper_runs["offset-free-eompc"].arrays["position_true"])


def test_a_session_holds_as_a_single_run(paper_runs):
    """A sweep's session resets its FMU to the hold's start time for every run."""
    with Session() as session:
        first = session.run(sc.load("paper"), logs=[])
        again = session.run(sc.load("paper"), logs=[])
    expected = paper_runs["offset-free-eompc"].arrays["position_true"]
    np.testing.assert_array_equal(first.arrays["position_true"], expected)
    np.testing.assert_array_equal(again.arrays["position_true"], expected)


def test_an_actuation_delay_carries_its_queue_over_from_the_hold():
    """With `--actuation-delay 1` the current at t = 0 is the hold's last computed one, holding the
    carriage (-0.35 A), not u_0 again; the delayed loop starts settled too (measured 1.36 um)."""
    result = master.run(sc.load("paper", ["controller.input_delay=1"]), logs=[], actuation_delay=1)
    a = result.arrays
    np.testing.assert_array_equal(a["current"][1:], a["current_computed"][:-1])
    assert a["current"][0] == pytest.approx(-0.35, abs=0.01) and a["current"][0] != a["current_computed"][0]
    assert drift(result) < DRIFT_LIMIT_M
    assert result.summary.actuation_delay == 1


def test_the_exported_system_refuses_the_hold(tmp_path):
    import models
    from cosim.export.ssp import SspError, write_ssp

    plant, controller = models.ensure_fmu("linear_motor", 2), controller_fmu("paper", "offset-free-eompc", 2)
    with pytest.raises(SspError, match=r"^settle_before = 1 s: the exported system starts both FMUs at t = 0"):
        write_ssp(plant, controller, sc.load("paper"), tmp_path / "x.ssp")
    assert not (tmp_path / "x.ssp").exists()


@pytest.mark.parametrize("version", [2, 3])
def test_the_controller_fmu_holds_as_the_python_controller(paper_runs, version):
    exported = master.run(
        sc.load("paper"), controller_fmu=controller_fmu("paper", "offset-free-eompc", version), logs=[]
    )
    python = paper_runs["offset-free-eompc"]
    assert np.array_equal(exported.arrays["horizon"], python.arrays["horizon"])
    assert np.max(np.abs(exported.arrays["current"] - python.arrays["current"])) <= 1e-9
    assert exported.summary.settle_disturbance_estimate_A == pytest.approx(
        python.summary.settle_disturbance_estimate_A, abs=1e-9
    )
    assert drift(exported) < DRIFT_LIMIT_M


def test_the_controller_fmu_with_an_actuation_delay_holds():
    s = sc.load("paper", ["controller.input_delay=1"])
    python = master.run(s, logs=[], actuation_delay=1)
    path = controller_fmu("paper", "offset-free-eompc", 2, ("controller.input_delay=1",))
    exported = master.run(s, controller_fmu=path, logs=[], actuation_delay=1)
    assert np.max(np.abs(exported.arrays["current"] - python.arrays["current"])) <= 1e-9
    assert np.max(np.abs(exported.arrays["position_true"] - python.arrays["position_true"])) <= 1e-9


def test_a_controller_fmu_failing_in_the_hold_ends_the_run_in_one_line(tmp_path):
    prepared = master.prepare(
        sc.load("paper"), controller_fmu=controller_fmu("paper", "eompc", 2), logs=["mcap"], out=tmp_path
    )
    wrong = replace(prepared, controller=replace(prepared.controller, dt=0.02))
    summary = master.execute(wrong).summary
    assert summary.status == "failed" and summary.steps == 0 and summary.settle_motion_m is None
    assert "fmi2DoStep returned ERROR at t = -2 s" in summary.error and "\n" not in summary.error
    assert Path(summary.logs["mcap"]).is_file()


def test_the_logs_start_at_t0_and_the_summary_says_the_hold(tmp_path):
    result = master.run(sc.load("paper", ["duration=0.5"]), logs=["rrd", "mcap"], out=tmp_path / "run")
    for read, read_summary, kind in ((read_rrd, read_rrd_summary, "rrd"), (read_mcap, read_mcap_summary, "mcap")):
        path = result.summary.logs[kind]
        signals = read(Path(path))
        np.testing.assert_allclose(signals["t"], np.arange(50) * 0.01, atol=1e-12)
        np.testing.assert_array_equal(signals["position_true"], result.arrays["position_true"])
        summary = read_summary(Path(path))
        assert summary is not None and summary["summary"]["settle_before_s"] == 1.0
    stored = json.loads(Path(result.summary.logs["summary"]).read_text())
    assert stored["settle_disturbance_estimate_A"] == pytest.approx(0.349, abs=0.002)
    assert stored["settle_disturbance_caught_A"] == pytest.approx(0.307, abs=0.01)


def test_the_report_says_the_hold(paper_runs, capsys):
    report.print_run(paper_runs["offset-free-eompc"].summary)
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "servo hold before t = 0" in ln)
    assert re.search(r"1 s \(carriage moved 2\d\d um, caught 0\.3\d\d A, d-hat 0\.349\d A at its end\)", line), line


CLI = [sys.executable, "-c", "from cosim.entry import main; main()", "run", "paper", "--no-logs", "--json"]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("-0.1", "settle_before (from --set): expected a hold time >= 0 s before t = 0 (0: none), found -0.1"),
        (
            "0.005",
            "settle_before (from --set): expected a whole number of sample times 0.01 s (0: no hold), found 0.005 s",
        ),
        ("'soon'", "settle_before (from --set): expected a number, found the string 'soon'"),
        ("inf", "settle_before (from --set): expected a finite number, found inf"),
    ],
)
def test_a_bad_hold_is_a_one_line_error_with_exit_code_2(value, message):
    done = subprocess.run([*CLI, "--set", f"settle_before={value}"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0] == f"Error: scenario 'paper': {message}"


def test_the_real_time_factor_is_the_runs_seconds_per_second_of_its_loop(monkeypatch) -> None:
    """The loop's clock starts at sample 0, after the 1 s hold: the real-time factor is the run's
    2.5 simulated seconds per wall second of its loop, with a hold or without one, for the Python
    controller and the controller FMU (the C loop)."""
    from cosim import pacing, preroll

    done: list[str] = []  # what had happened when the loop's clock started
    for name in ("hold_controller", "hold_controller_fmu"):
        original = getattr(preroll, name)

        def held(*args, _original=original, **kwargs):
            outcome = _original(*args, **kwargs)
            done.append("hold")
            return outcome

        monkeypatch.setattr(preroll, name, held)
    start = pacing.LoopClock.start
    monkeypatch.setattr(pacing.LoopClock, "start", lambda self: (done.append("clock"), start(self))[1])
    from cosim import cloop

    fmu = controller_fmu("paper", "offset-free-eompc", 2)
    for sets, controller in (([], None), (["settle_before=0"], None), ([], fmu)):
        done.clear()
        c_loops = cloop.calls
        summary = master.run(sc.load("paper", sets), logs=[], controller_fmu=controller).summary
        assert summary.real_time_factor * summary.wall_time_s == pytest.approx(2.5, rel=1e-12)
        assert done == (["clock"] if sets else ["hold", "clock"]), (sets, controller)
        assert cloop.calls == c_loops + (controller is not None)
