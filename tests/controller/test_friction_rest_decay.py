"""``friction_rest_decay``: after the arrival a carriage starts from rest with the Coulomb level as the
reversals decayed it (down to 0.7 Fc^), not the full modelled level. Unit checks on
controller.friction, runs of the stick-slip `motor` plant (real FMU, real solver), and the C step."""

import numpy as np
import pytest

import controller as ctl
from benchmarks.grid_stick_slip import FULL, LISTED, Worst
from controller.friction import FrictionModel
from cosim import master
from cosim import scenario as sc
from cosim.export.binding import CStep
from cosim.export.generate import export_c

ROWS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # states [position, velocity, d]
ON = "controller.by_kind.offset-free-eompc.friction_rest_decay=true"


def reversed_twice(rest_decay):
    """Arrived (K* = 0), not held (50 um off), moving up, down and up again: two reversals."""
    model = FrictionModel(0.3, 1e-6, 1e-3, ROWS, rest_decay=rest_decay)
    model.reset()
    model.holding = False
    for speed in (5e-3, -5e-3, 5e-3):
        model.disturbance(np.array([-50e-6, speed, 0.0]), -50e-6, 0.0, 0)
    return model


def test_from_rest_the_decayed_level_is_compensated():
    """Two reversals: 0.85^2 0.3 = 0.21675 A; at rest with the set point above, the known friction is
    -0.21675 A with the setting and the full -0.3 A without."""
    on, off = reversed_twice(True), reversed_twice(False)
    assert on.level == pytest.approx(0.3 * 0.85**2, rel=1e-12) == off.level
    assert on.disturbance(np.array([-50e-6, 0.0, 0.0]), -50e-6, 0.0, 0)[0] == pytest.approx(-0.3 * 0.85**2)
    assert off.disturbance(np.array([-50e-6, 0.0, 0.0]), -50e-6, 0.0, 0)[0] == pytest.approx(-0.3)


def test_the_decay_stops_at_the_class_s_lowest_level():
    model = reversed_twice(True)
    for k in range(20):
        speed = 5e-3 if k % 2 else -5e-3
        model.disturbance(np.array([-50e-6, speed, 0.0]), -50e-6, 0.0, 0)
    assert model.level == pytest.approx(0.7 * 0.3, rel=1e-12)
    assert reversed_twice(False).floor == 0.5


def test_a_non_boolean_setting_is_named():
    with pytest.raises(ctl.SettingsError, match=r"^friction_rest_decay: expected true or false but found 'yes'$"):
        ctl.ControllerSettings(friction_coulomb=0.3, friction_rest_decay="yes")


def test_a_coulomb_level_below_the_modelled_one_no_longer_cycles():
    """Coulomb 0.21 A against Fc^ = 0.30 A: 20.7 um RMS without the setting (seed 1); with it the targets
    are met on seeds 1-3 (RMS <= 1.5 um, settled inside 2 um <= 0.2 s after the arrival)."""
    off, on = Worst(), Worst()
    off.add(FULL["Coulomb 0.21 A"], 1)
    for seed in (1, 2, 3):
        on.add([*FULL["Coulomb 0.21 A"], ON], seed)
    assert off.rms > 15e-6 and on.ok()


def test_the_nominal_move_still_lands():
    worst = Worst()
    for seed in (1, 2, 3):
        worst.add([*LISTED["nominal 0.2 m in 0.6 s"], ON], seed)
    assert worst.ok()


def test_the_c_step_decays_as_python_does(tmp_path):
    """The exported C step replays a Coulomb 0.21 A run with the setting: currents within 1e-9 A."""
    scenario = sc.load("motor", [*FULL["Coulomb 0.21 A"], ON])
    a = master.run(scenario, logs=[]).arrays
    y, y_ref, k_star = a["position_measured"], a["position_ref"], a["k_star"].astype(int)
    py = master.build_controller(scenario, "offset-free-eompc")
    py.reset(y[:1])
    assert py.friction is not None and py.friction.rest_decay
    worst = 0.0
    with CStep(export_c(scenario, None, tmp_path / "c")) as step:
        step.reset(y[:1])
        for k in range(y.size):
            p = py.step(y[k : k + 1], ctl.Reference(y_ref[k : k + 1], int(k_star[k])))
            c = step.step(y[k : k + 1], y_ref[k : k + 1], int(k_star[k]))
            worst = max(worst, abs(float(c.u[0] - p.u[0])))
    assert worst <= 1e-9
