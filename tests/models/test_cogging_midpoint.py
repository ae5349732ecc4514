"""The linear motor's cogging over an internal step is taken at the step's predicted midpoint x + v h/2
(second order in the internal step h), so that the default internal_step of 1 ms is closer to a fine
reference than the former rule (the cogging held at its value at the step's start, first order) was
at its default of 0.1 ms: README.md, Integration. The former rule's figures, measured before the
change with the same runs: open loop 1.38, 2.75, 1.57, 2.31 um (the four CASES); closed loop (noise
0) 0.48 um (motor), 0.97 um (motor, cogging x2), 0.51 um (paper), 1.02 um (paper, cogging x2)."""

from __future__ import annotations

import numpy as np
import pytest
from linear_motor_harness import VERSIONS, motion_input

from cosim import master, scenario

REFERENCE_STEP = 1e-5  # the midpoint rule at 1e-5 s is within 2e-10 m of it at 1e-6 s on these runs
# (friction model, cogging scale, the bound [m] on the default's largest position error, open loop)
CASES = [("physical", 1.0, 0.25e-6), ("physical", 2.0, 0.4e-6), ("paper", 1.0, 0.7e-6), ("paper", 2.0, 1.6e-6)]


def positions(sim, version: int, friction: str, scale: float, step: float | None) -> np.ndarray:
    """Positions over 2 s of motion_input at 10 ms samples (moves, stops, reversals, up to 0.25 m/s)
    through the cogging; `step` None: the FMU's default internal_step."""
    extra = {} if step is None else {"internal_step": step}
    s = sim(version, friction_model=friction, cogging_scale=scale, **extra)
    return np.array([r[0] for r in s.run(motion_input(200), 0.01)])


def test_the_default_internal_step_is_1_ms(plant_files):
    for description in plant_files("linear_motor").descriptions.values():
        (var,) = [v for v in description.modelVariables if v.name == "internal_step"]
        assert float(var.start) == 1e-3


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize(("friction", "scale", "bound"), CASES)
def test_the_default_is_within_a_fraction_of_the_former_error_open_loop(sim, version, friction, scale, bound):
    ref = positions(sim, version, friction, scale, REFERENCE_STEP)
    error = np.max(np.abs(positions(sim, version, friction, scale, None) - ref))
    assert error <= bound, f"{friction}, cogging x{scale:g}: {error:.3e} m from the reference"


@pytest.mark.parametrize(("friction", "scale"), [(f, s) for f, s, _ in CASES])
def test_the_error_is_second_order_in_the_internal_step(sim, friction, scale):
    """A tenth of the step, a hundredth of the error (at least 1/50: the table's kinks cost a little)."""
    ref = positions(sim, 2, friction, scale, REFERENCE_STEP)
    coarse, fine = (np.max(np.abs(positions(sim, 2, friction, scale, h) - ref)) for h in (1e-3, 1e-4))
    assert fine <= coarse / 50, f"{friction}, cogging x{scale:g}: {coarse:.3e} m at 1 ms, {fine:.3e} m at 0.1 ms"


@pytest.mark.parametrize(
    ("name", "sets", "bound"),
    [
        ("motor", [], 0.05e-6),
        ("motor", ["plant.parameters.cogging_scale=2"], 0.1e-6),
        ("paper", [], 0.07e-6),
        ("paper", ["plant.parameters.cogging_scale=2"], 0.17e-6),
    ],
)
def test_the_default_is_closer_than_the_former_default_closed_loop(name, sets, bound):
    """The scenario run without noise: the true position with the default internal_step against the
    reference step, at most a sixth of the former rule's error at its default (module docstring;
    measured 0.031, 0.061, 0.039, 0.118 um)."""
    runs = [
        master.run(scenario.load(name, ["noise.std=0", *sets, *step]), logs=[]).arrays["position_true"]
        for step in ([], [f"plant.parameters.internal_step={REFERENCE_STEP}"])
    ]
    error = np.max(np.abs(runs[0] - runs[1]))
    assert error <= bound, f"{name} {sets}: {error:.3e} m from the reference"
