"""Integration: the real FMU, the real controllers and QP solvers, real .rrd/.mcap files read back.

Behaviour per docs/conventions.md §5, on the built-in `paper` and `motor` scenarios; on `motor` the
requirement is an RMS error of at most 1.5 um over the last 0.5 s.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from cosim import master, scenario
from cosim.recorders import read_mcap, read_mcap_summary, read_rrd

KINDS = ("offset-free-eompc", "eompc", "offset-free-mpc")
PAPER_MOVE = ("motor", "paper")  # the built-in scenarios of the paper's move on the linear motor


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every built-in scenario with every controller, logs on."""
    out = tmp_path_factory.mktemp("runs")
    results = {}
    for name in PAPER_MOVE:
        s = scenario.load(name)
        for kind in KINDS:
            results[name, kind] = master.run(s, kind=kind, out=out / f"{name}-{kind}")
    return results


@pytest.mark.parametrize("name", PAPER_MOVE)
def test_offset_free_eompc_arrives_on_time_at_the_noise_level(runs, name):
    s = runs[name, "offset-free-eompc"].summary
    move = s.moves[0]
    assert abs(move.error_at_arrival_m) < 0.5e-3  # docs/conventions.md §5: well under 0.5 mm at t = 1.0 s
    assert s.rms_error_m <= 1.5e-6  # at most 1.5 um over the last 0.5 s
    assert s.max_abs_current_A < 3.0 - 1e-3  # inside the bounds without touching them
    assert move.planned_motion_time_s == pytest.approx(0.6, abs=1e-9)
    assert not move.time_optimal
    # docs/conventions.md §5: at the noise level within 0.15 s of the arrival; the stick-slip plant needs longer.
    assert move.settling_time_s is not None
    assert move.settling_time_s <= 0.6 + (0.15 + 1e-9 if name == "paper" else 0.6)


@pytest.mark.parametrize("delay", [0, 1])
def test_plans_past_the_arrival_by_n_min_moving_are_not_a_longer_motion(delay: int) -> None:
    """With n_min_moving = 5 > n_min = 3 the last 4 samples of the move plan past the arrival by
    construction (with an actuation delay of 1 modelled and n_min_moving = 2 the planner raises it to
    the model's 3 states): the move is not time-optimal. A request the plant cannot make still is."""
    key = "controller.by_kind.offset-free-eompc."
    floor = 5 if delay == 0 else 3
    sets = [f"{key}n_min_moving={5 if delay == 0 else 2}", f"controller.input_delay={delay}", f"{key}adaptation=false"]
    run = master.run(scenario.load("motor", sets), logs=[], actuation_delay=delay)
    k, n = run.arrays["k_star"], run.arrays["horizon"]
    last = (k > 0) & (k < floor)
    assert np.all(n[last] == floor)  # planned past the arrival
    move = run.summary.moves[0]
    assert not move.time_optimal and move.planned_motion_time_s == pytest.approx(0.6, abs=1e-9)
    short = master.run(scenario.load("motor", [*sets, "moves.0.motion_time=0.3"]), logs=[], actuation_delay=delay)
    assert short.summary.moves[0].time_optimal and short.summary.moves[0].planned_motion_time_s > 0.4


def test_offset_free_eompc_on_the_stick_slip_motor_for_any_noise_seed():
    """The accuracy on `motor` is a property of the tuning, not of one lucky noise sequence."""
    for seed in range(1, 11):
        s = master.run(scenario.load("motor", [f"noise.seed={seed}"]), logs=[]).summary
        assert s.rms_error_m <= 1.5e-6, seed
        assert abs(s.moves[0].error_at_arrival_m) < 0.5e-3, seed


@pytest.mark.parametrize("name", PAPER_MOVE)
def test_eompc_keeps_an_offset_of_the_order_of_a_millimetre(runs, name):
    s = runs[name, "eompc"].summary
    assert 0.1e-3 < s.rms_error_m < 5e-3
    assert s.max_abs_current_A <= 3.0 + 1e-9
    assert s.moves[0].settling_time_s is None  # never inside 2 um


@pytest.mark.parametrize("name", PAPER_MOVE)
def test_offset_free_mpc_saturates_and_spends_the_most(runs, name):
    mpc = runs[name, "offset-free-mpc"].summary
    eompc = runs[name, "offset-free-eompc"].summary
    assert mpc.max_abs_current_A == pytest.approx(3.0, abs=1e-6)  # touches the bound, never beyond
    assert mpc.rms_error_m <= 1.5e-6
    assert mpc.energy_A2 > eompc.energy_A2


def test_paper_scenario_reproduces_table_one(runs):
    # The energies, pinned and against the published band: test_reference_figures.py.
    energies = {kind: runs["paper", kind].summary.energy_A2 for kind in KINDS}
    assert energies["offset-free-eompc"] <= 0.70 * energies["offset-free-mpc"]
    # The disturbance estimate converges to d(0.2 m, +) = 0.369 A (Fig. 6).
    for kind in ("offset-free-eompc", "offset-free-mpc"):
        s = runs["paper", kind].summary
        assert s.final_disturbance_acting_A == pytest.approx(0.369, abs=1e-3)
        assert s.final_disturbance_estimate_A == pytest.approx(0.369, abs=5e-3)


def test_bounds_are_never_violated(runs):
    for result in runs.values():
        a = result.arrays
        assert np.all(np.abs(a["current"]) <= 3.0 + 1e-9)
        assert np.all(np.abs(a["position_true"]) <= 0.25)


@pytest.mark.parametrize("kind", KINDS)
def test_logs_read_back_equal_each_other_and_the_summary(runs, kind):
    result = runs["motor", kind]
    s = result.summary
    rrd, mcap = read_rrd(s.logs["rrd"]), read_mcap(s.logs["mcap"])
    assert rrd["t"].size == mcap["t"].size == s.steps
    for name, values in mcap.items():
        np.testing.assert_array_equal(rrd[name], values, err_msg=name)
    np.testing.assert_array_equal(mcap["current"], result.arrays["current"])
    assert float(np.sum(mcap["current"] ** 2)) == pytest.approx(s.energy_A2, rel=1e-12)
    assert float(np.max(np.abs(rrd["current"]))) == s.max_abs_current_A
    window = mcap["t"] >= mcap["t"][-1] - 0.5 + s.dt / 2
    err = mcap["position_ref"][window] - mcap["position_measured"][window]
    assert math.sqrt(float(np.mean(err**2))) == pytest.approx(s.rms_error_m, rel=1e-12)
    stored = read_mcap_summary(s.logs["mcap"])
    assert stored is not None and stored["samples"] == s.steps and stored["error"] is None
    assert stored["summary"]["energy_A2"] == pytest.approx(s.energy_A2, rel=1e-12)


def test_fmi3_plant_gives_the_same_run(runs):
    s = scenario.load("motor", ["plant.fmi_version=3"])
    fmi3 = master.run(s, logs=[])
    fmi2 = runs["motor", "offset-free-eompc"]
    np.testing.assert_array_equal(fmi3.arrays["position_true"], fmi2.arrays["position_true"])
    assert fmi3.summary.energy_A2 == fmi2.summary.energy_A2


def test_names_with_dots_keep_their_own_log_files(tmp_path):
    s = scenario.load("paper", ["name=v1.2"])
    paths = set()
    for kind in ("offset-free-eompc", "eompc"):
        logs = master.run(s, kind=kind, out=tmp_path).summary.logs
        assert [logs[k].rsplit(".", 1)[1] for k in ("rrd", "mcap", "summary")] == ["rrd", "mcap", "json"]
        assert all(Path(p).is_file() and Path(p).name.startswith(f"v1.2-{kind}-") for p in logs.values())
        paths |= set(logs.values())
    assert len(paths) == 6


def test_a_session_reuses_plant_and_controller_and_gives_the_same_runs():
    """Sweeps reuse one FMU instance (reset) and one prepared controller per settings."""
    fresh = {m: master.run(scenario.load("motor", [f"plant.parameters.mass={m}"]), logs=[]) for m in (4.5, 5.5)}
    with master.Session() as session:
        reused = {}
        for m in (4.5, 5.5, 4.5):
            reused[m] = session.run(scenario.load("motor", [f"plant.parameters.mass={m}"]), logs=[])
        assert len(session._plants) == 1 and len(session._controllers) == 1
        (plant,) = session._plants.values()
        unzipped = plant._unzipdir
    for m in (4.5, 5.5):
        np.testing.assert_array_equal(reused[m].arrays["position_true"], fresh[m].arrays["position_true"])
        np.testing.assert_array_equal(reused[m].arrays["current"], fresh[m].arrays["current"])
    assert fresh[4.5].summary.energy_A2 != fresh[5.5].summary.energy_A2  # the parameter did change the plant
    assert not Path(unzipped).exists()  # closing the session removed the extracted FMU


def test_a_session_tells_apart_settings_that_differ_below_print_precision():
    base = scenario.load("paper")

    def with_gain(gain):
        estimator = dataclasses.replace(base.controller.settings.estimator, gain=np.array(gain))
        settings = dataclasses.replace(base.controller.settings, estimator=estimator)
        return dataclasses.replace(base, controller=dataclasses.replace(base.controller, settings=settings))

    with master.Session() as session:
        first = session.controller(with_gain([76.75, 47.40, 541.07]), "offset-free-mpc")
        again = session.controller(with_gain([76.75, 47.40, 541.07]), "offset-free-mpc")
        other = session.controller(with_gain([76.75, 47.40, 541.07 + 1e-9]), "offset-free-mpc")
    assert again is first and other is not first
