"""Physical friction on every plant: driven to a stop under a current inside the static band, the
driven mass stops once, without the velocity changing sign, and stays held."""

from __future__ import annotations

import numpy as np
import pytest
from fmu_harness import VERSIONS
from plants import HARNESSES

# plant -> (the driven mass's position and velocity outputs)
DRIVEN = {"linear_motor": ("position", "velocity"), "flexible_axis": ("motor_position", "motor_velocity")}
# (plant, static_current): the default breakaway level and one above it
BANDS = [("linear_motor", 0.30), ("linear_motor", 0.36), ("flexible_axis", 0.2), ("flexible_axis", 0.25)]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize(("plant", "static"), BANDS)
def test_physical_friction_stops_without_sign_chattering(open_sim, version, plant, static):
    outputs = HARNESSES[plant].OUTPUTS
    position, velocity = (outputs.index(name) for name in DRIVEN[plant])
    stuck = outputs.index("stuck")
    s = open_sim(plant, version, static_current=static)
    s.run([1.0] * 30, 0.01)  # accelerate for 0.3 s
    rows = s.run([0.05] * 1000, 0.001)  # coast to rest and stay: 0.05 A is inside the band
    velocities = np.array([r[velocity] for r in rows])
    assert np.all(velocities >= 0.0), "velocity changed sign"
    stop = int(np.argmax(velocities == 0.0))
    assert 0 < stop < 500
    assert np.all(velocities[stop:] == 0.0) and all(r[stuck] for r in rows[stop:])
    held = np.array([r[position] for r in rows[stop:]])
    assert np.max(np.abs(held - held[0])) <= 1e-12
    if plant == "flexible_axis":
        load = np.array([r[outputs.index("load_position")] for r in rows[stop:]])
        assert np.ptp(load) > 1e-6, "the load rings on the spring while the motor is held"
