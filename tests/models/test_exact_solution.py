"""Friction off, every plant's FMU is the exact zero-order-hold solution of its linear model (each
harness's `zoh`, scipy's expm): over 1 s at several step lengths, and over steps shorter than and not
multiples of the internal step."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmu_harness import VERSIONS
from plants import HARNESSES, PLANTS


def current(t: float) -> float:
    """A test input that changes at every step: a sine with an offset and a sign change."""
    return 0.4 + 1.5 * math.sin(2 * math.pi * 1.3 * t)


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("h", [0.01, 0.001, 0.0033])
def test_friction_off_matches_exact_zoh_to_1e_9_m_over_1_s(open_sim, plant, version, h):
    harness = HARNESSES[plant]
    s = open_sim(plant, version, **{harness.FRICTION: "off"})
    n_full = int(math.floor(1.0 / h + 1e-9))
    steps = [h] * n_full
    if 1.0 - n_full * h > 1e-12:
        steps.append(1.0 - n_full * h)  # 3.3 ms: 303 steps then one of 0.1 ms, ending exactly at 1 s
    positions = list(harness.POSITIONS)
    velocities = [i + 1 for i in positions]
    x = np.zeros(2 * len(positions))
    worst_position = worst_velocity = 0.0
    t = 0.0
    for step in steps:
        u = current(t)
        s.set(harness.INPUT, u)
        s.step(step)
        ad, bd = harness.zoh(step)
        x = ad @ x + bd * u
        t += step
        error = np.abs(harness.states(s) - x)
        worst_position = max(worst_position, float(error[positions].max()))
        worst_velocity = max(worst_velocity, float(error[velocities].max()))
    assert s.get("time") == pytest.approx(1.0, abs=1e-12)
    assert abs(x[positions[-1]]) > harness.LEAST_TRAVEL, "the test input must move the plant"
    assert worst_position < 1e-9, f"max |x - x_zoh| = {worst_position:.3e} m"
    assert worst_velocity < 1e-9, f"max |v - v_zoh| = {worst_velocity:.3e} m/s"
    print(f"{plant} FMI {version}, h = {h}: max |x - x_zoh| = {worst_position:.2e} m, |v - v_zoh| {worst_velocity:.2e}")


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_steps_shorter_than_and_not_multiples_of_the_internal_step_end_exactly(open_sim, plant, version):
    harness = HARNESSES[plant]
    s = open_sim(plant, version, internal_step=1e-4, **{harness.FRICTION: "off"})
    positions = list(harness.POSITIONS)
    x = np.zeros(2 * len(positions))
    t = 0.0
    worst = 0.0
    for k, step in enumerate([3.7e-5, 2.5e-4, 1.23e-4, 1e-4, 7e-6, 0.01, 0.00333] * 5):
        u = 2.0 if k % 3 else -1.0
        s.set(harness.INPUT, u)
        s.step(step)
        t += step
        ad, bd = harness.zoh(step)
        x = ad @ x + bd * u
        assert s.get("time") == t  # the FMU advances exactly by each requested step
        worst = max(worst, float(np.max(np.abs(harness.states(s)[positions] - x[positions]))))
    assert worst < 1e-12, f"max |x - x_zoh| = {worst:.3e} m"
