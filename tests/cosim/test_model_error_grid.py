"""Arrival on time on the stick-slip motor with the model off in mass and damping together (issue 11).

The joint corners of mass +-20 % and damping +-30 % (the grid varies one at a time), both directions
and two distances, the real FMU with its friction and cogging and 0.5 um noise: the error at the
requested arrival stays within 50 um (measured 0.3-27 um). A motion time the plant cannot make is a
time-optimal move (0.2 m in 0.45 s needs about 3.8 A against the damping of 120 N s/m: over the 3 A
bound); it is said so, not counted here.
"""

from __future__ import annotations

import pytest

from cosim import master
from cosim import scenario as sc

P = "plant.parameters."
CORNERS = [(mass, damping) for mass in (4.0, 6.0) for damping in (65.0, 120.0)]


@pytest.mark.parametrize(("mass", "damping"), CORNERS)
@pytest.mark.parametrize("target", [0.2, -0.2, 0.05])
def test_the_arrival_is_on_time_with_mass_and_damping_off_together(mass: float, damping: float, target: float) -> None:
    overrides = [f"{P}mass={mass}", f"{P}damping={damping}", f"moves.0.target={target}"]
    move = master.run(sc.load("motor", overrides), logs=[]).summary.moves[0]
    assert not move.time_optimal
    assert abs(move.error_at_arrival_m or float("inf")) <= 50e-6


@pytest.mark.parametrize("target", [0.2, -0.2])
def test_a_time_the_heavier_damped_plant_cannot_make_is_time_optimal(target: float) -> None:
    """Damping 120 N s/m (30 % over the model), 0.2 m in 0.45 s: the planner finds the requested time
    infeasible during the move and says so (the nominal plant makes it: 0.42 s is its limit)."""
    heavy = [f"{P}damping=120", f"moves.0.target={target}", "moves.0.motion_time=0.45"]
    assert master.run(sc.load("motor", heavy), logs=[]).summary.moves[0].time_optimal
    nominal = [f"moves.0.target={target}", "moves.0.motion_time=0.45"]
    assert not master.run(sc.load("motor", nominal), logs=[]).summary.moves[0].time_optimal
