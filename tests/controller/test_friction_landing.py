"""controller.landing (``friction_landing``): a carriage that breaks away from rest after the arrival is
landed on the set point from the motion. Unit checks of its physics on the paper's model, and runs of
the stick-slip `motor` plant (real FMU, real solver) with the landing on and off. The exported C step
mirrors it: tests/cosim/test_export_c_grid.py replays a landing run."""

import math

import numpy as np
import pytest

import controller as ctl
from benchmarks.grid_stick_slip import FULL, LISTED, Worst
from controller.landing import Landing

ON = "controller.by_kind.offset-free-eompc.friction_landing=true"


def landing():
    return Landing(ctl.PAPER_MODEL, 1e-6)


def test_the_physics_comes_from_the_model():
    """alpha from the velocity pole 0.8311 (18.5 /s), k = C B / phi2(dt), phi1 and phi2 of a constant force."""
    land = landing()
    assert land.alpha == pytest.approx(-math.log(0.8311) / 0.01, rel=1e-12)
    assert land.phi1 == pytest.approx((1.0 - math.exp(-land.alpha * 0.01)) / land.alpha, rel=1e-12)
    assert land.phi2 == pytest.approx((0.01 - land.phi1) / land.alpha, rel=1e-12)
    assert land.gain == pytest.approx(0.0144 * 0.0156 / land.phi2, rel=1e-12)


def test_nothing_happens_while_the_carriage_rests():
    """At rest 18 um off with 0.5 um noise: the measurements stay put, so no landing starts."""
    land, rng = landing(), np.random.default_rng(3)
    for _ in range(50):
        y = 18e-6 + 0.5e-6 * rng.standard_normal()
        assert land.step(y, 0.0, 0.0, 1e-3, -0.4, 0.3) is None
    assert not land.active


def test_a_breakaway_is_stopped_on_the_set_point_by_its_own_physics():
    """Stuck at 18 um, the carriage jumps to 4 um in one sample under -0.44 A: the landing input makes a
    carriage with the model's physics and the disturbance the jump implies stop within 0.2 um of 0."""
    land = landing()
    for _ in range(3):
        assert land.step(18e-6, 0.0, 0.0, 1e-3, -0.44, 0.3) is None
    acting, u, landed = land.step(4e-6, 0.0, -2e-3, 1e-3, -0.44, 0.3)
    assert landed and not land.active
    speed = 14e-6 * land.phi1 / land.phi2  # towards the set point
    assert acting == pytest.approx(-(14e-6 / land.phi2 / land.gain - 0.44), rel=1e-12)
    # integrate v' = k (u + d) - alpha v from x = 4 um, v = -speed until it stops (fine steps)
    x, v, h = 4e-6, -speed, 1e-7
    while v < 0.0:
        v += (land.gain * (u + acting) - land.alpha * v) * h
        x += v * h
    assert abs(x) < 0.2e-6


def test_a_carriage_past_the_set_point_is_braked_by_friction_alone():
    land = landing()
    for _ in range(3):
        land.step(18e-6, 0.0, 0.0, 1e-3, -0.44, 0.3)
    acting, u, landed = land.step(-2e-6, 0.0, -2e-3, 1e-3, -0.44, 0.3)
    assert landed
    assert u + acting == pytest.approx(+0.3, rel=1e-9)  # u + cog = 0: only the friction -sign(v) Fc acts


def test_settings_name_what_is_wrong():
    with pytest.raises(ctl.SettingsError, match=r"^friction_landing: expected true or false but found 1$"):
        ctl.ControllerSettings(friction_coulomb=0.3, friction_landing=1)
    delayed = ctl.ControllerSettings(friction_coulomb=0.3, friction_landing=True, input_delay=1)
    with pytest.raises(ctl.SettingsError, match=r"^friction_landing: expected input_delay = 0 but found 1$"):
        ctl.make_controller("offset-free-eompc", ctl.PAPER_MODEL, delayed)


def test_the_default_builds_no_landing():
    tuned = ctl.ControllerSettings(friction_coulomb=0.3)
    friction = ctl.make_controller("offset-free-eompc", ctl.PAPER_MODEL, tuned).friction
    assert friction is not None and friction.landing is None


def test_a_breakaway_above_the_coulomb_level_is_landed():
    """Breakaway 0.36 A (1.2 Fc), seed 1: the planner's correction settles 0.95 s after the arrival, the
    landing 0.05 s (over seeds 1-10 the planner settles within 0.2 s on 8, the landing on 7: it is
    opt-in)."""
    off, on = Worst(), Worst()
    off.add(LISTED["breakaway 0.36 A"], 1)
    on.add([*LISTED["breakaway 0.36 A"], ON], 1)
    assert on.ok() and on.settle is not None and on.settle <= 0.1
    assert off.settle is None or off.settle > 0.2


def test_a_coulomb_level_below_the_modelled_one_cycles_less():
    """Coulomb 0.21 A against Fc^ = 0.30 A: a 20-26 um limit cycle on every seed 1-10 without the landing,
    at most 1.5 um RMS on 4 of them with it (7 before the friction moved to the plant's units at the
    arrival, session 8; 6 before the estimate was set at rest at a hold's end, session 10, which left the
    class with the landing as it was: 150 and 176 of 450 runs with the friction off the model and with
    the Coulomb level known, 150 and 174 before)."""
    off, below = Worst(), 0
    off.add(FULL["Coulomb 0.21 A"], 1)
    for seed in range(1, 11):
        on = Worst()
        on.add([*FULL["Coulomb 0.21 A"], ON], seed)
        below += on.rms <= 1.5e-6
    assert off.rms > 15e-6 and below >= 4


def test_the_c_step_lands_as_python_does(tmp_path):
    """The exported C step replays a landing run (breakaway 0.36 A, seed 1): the landing is taken at the
    same samples and the currents agree within 1e-9 A."""
    from cosim import master
    from cosim import scenario as sc
    from cosim.export.binding import CStep
    from cosim.export.generate import export_c

    scenario = sc.load("motor", [*LISTED["breakaway 0.36 A"], ON])
    a = master.run(scenario, logs=[]).arrays
    y, y_ref, k_star = a["position_measured"], a["position_ref"], a["k_star"].astype(int)
    py = master.build_controller(scenario, "offset-free-eompc")
    py.reset(y[:1])
    assert py.friction is not None and py.friction.landing is not None
    worst = 0.0
    with CStep(export_c(scenario, None, tmp_path / "c")) as step:
        step.reset(y[:1])
        for k in range(y.size):
            p = py.step(y[k : k + 1], ctl.Reference(y_ref[k : k + 1], int(k_star[k])))
            c = step.step(y[k : k + 1], y_ref[k : k + 1], int(k_star[k]))
            worst = max(worst, abs(float(c.u[0] - p.u[0])))
    assert py.friction.landing.landings >= 1 and worst <= 1e-9


def test_the_c_step_with_the_landing_and_the_rest_decay_compiles_without_a_warning(tmp_path):
    """-std=c99 -pedantic -Wall -Wextra -Werror, as every built-in export (test_export_c.py)."""
    import os
    import subprocess

    from cosim import scenario as sc
    from cosim.export.generate import export_c
    from models.build import find_compiler

    rest_decay = "controller.by_kind.offset-free-eompc.friction_rest_decay=true"
    export = export_c(sc.load("motor", [ON, rest_decay]), None, tmp_path / "c")
    command = [*find_compiler(), "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-c", "-o", os.devnull]
    command += [f"-I{export.dir / d}" for d in export.include_dirs] + [str(export.dir / "eompc.c")]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
