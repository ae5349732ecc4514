"""A grid of controllers and moves no single test names: for each, the exported C step replays the
closed-loop run of the Python controller with the same N, K* and status, and currents within
CURRENT_TOL."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import controller as ctl
from cosim import master
from cosim import scenario as sc
from cosim.export.binding import CStep
from cosim.export.generate import export_c

CURRENT_TOL = 1e-9
"""A. Only where the tuning makes the loop ring does the different rounding of the two summation
orders grow past it: the flexible axis with a 20 Hz estimator (53.8 um RMS, against 0.36 um with its
own 4 Hz) reached 3.1e-9 A after 126 samples. That case is not in the grid; 6 Hz is."""

# (scenario, kind, overrides): horizons, bounds, weights, estimators, friction, delay and moves varied
GRID = [
    ("motor", "offset-free-eompc", ["controller.n_max=40", "moves.0.motion_time=0.35", "moves.0.target=-0.1"]),
    ("motor", "eompc", ["controller.u_max=1.5", "controller.u_min=-2.0", "moves.0.motion_time=0.3"]),
    ("paper", "offset-free-eompc", ["controller.y_max=0.21", "controller.r=3.0", "noise.seed=7"]),
    ("paper", "eompc", ["controller.n_min=10", "moves.0.target=1e-5", "moves.0.motion_time=0.05"]),
    ("motor", "offset-free-eompc", ["controller.by_kind.offset-free-eompc.friction_coulomb=0.2", "noise.std=2e-6"]),
    ("flexible", "offset-free-eompc", ["controller.by_kind.offset-free-eompc.estimator.bandwidth_hz=6"]),
    (  # controller.landing: breakaways landed (stick-slip above the Coulomb level)
        "motor",
        "offset-free-eompc",
        ["controller.by_kind.offset-free-eompc.friction_landing=true", "plant.parameters.static_current=0.36"],
    ),
    ("paper", "offset-free-eompc", ["controller.input_delay=2", "controller.estimator.gain=[]", "moves.0.time=0.13"]),
    (
        "motor",
        "offset-free-eompc",
        ["moves=[{time=0.1, target=0.05, motion_time=0.4}, {time=0.9, target=-0.02, motion_time=0.25}]"],
    ),
]


@pytest.mark.parametrize(("name", "kind", "overrides"), GRID, ids=[f"{g[0]}-{g[1]}-{i}" for i, g in enumerate(GRID)])
def test_the_c_step_equals_python_across_a_grid(name: str, kind: str, overrides: list[str], tmp_path: Path) -> None:
    scenario = sc.load(name, overrides)
    a = master.run(scenario, kind=kind, logs=[]).arrays
    y, y_ref, k_star = a["position_measured"], a["position_ref"], a["k_star"].astype(int)
    py = master.build_controller(scenario, kind)
    py.reset(y[:1])
    with CStep(export_c(scenario, kind, tmp_path / "c")) as step:
        step.reset(y[:1])
        for k in range(y.size):
            p = py.step(y[k : k + 1], ctl.Reference(y_ref[k : k + 1], int(k_star[k])))
            c = step.step(y[k : k + 1], y_ref[k : k + 1], int(k_star[k]))
            assert (c.n, c.k_star, step.status_text(c.status)) == (p.n, p.k_star, p.status), k
            assert abs(c.u[0] - p.u[0]) <= CURRENT_TOL, (k, c.u[0], p.u[0])
    assert np.isfinite(a["current"]).all()
