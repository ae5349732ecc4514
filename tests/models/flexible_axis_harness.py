"""The flexible axis's input, outputs, defaults and exact linear model for the tests (the driver is
fmu_harness.Sim)."""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from fmu_harness import VERSIONS
from fmu_harness import Sim as _Sim
from scipy.linalg import expm

__all__ = [
    "DEFAULTS",
    "FRICTION",
    "INPUT",
    "LEAST_TRAVEL",
    "OUTPUTS",
    "POSITIONS",
    "VERSIONS",
    "Sim",
    "motion_input",
    "state_matrices",
    "states",
    "zoh",
]

INPUT = "motor_current"
OUTPUTS = ("load_position", "load_velocity", "motor_position", "motor_velocity", "friction_current", "stuck")
FRICTION = "friction"  # the parameter that selects the friction model
Sim = partial(_Sim, input_name=INPUT, outputs=OUTPUTS)
"""A flexible-axis FMU instance: Sim(unzip_dir, description, version)."""

DEFAULTS = {
    "motor_mass": 3.0,
    "load_mass": 2.0,
    "stiffness": 1.0e4,
    "coupling_damping": 2.0,
    "motor_damping": 30.0,
    "load_damping": 1.0,
    "force_constant": 20.0,
    "coulomb_current": 0.2,
    "static_current": 0.2,
}
"""The documented default parameters (README.md), which the model descriptions must carry."""
POSITIONS = (0, 2)  # the positions among `states`
LEAST_TRAVEL = 0.1  # m that the exact-solution tests' input moves the load at least


def states(s) -> np.ndarray:
    """(motor_position, motor_velocity, load_position, load_velocity), the order of state_matrices."""
    return np.array([s.get("motor_position"), s.get("motor_velocity"), s.get("load_position"), s.get("load_velocity")])


def state_matrices(p: dict = DEFAULTS) -> tuple[np.ndarray, np.ndarray]:
    """A, B of the friction-free axis, state (motor_position, motor_velocity, load_position,
    load_velocity), input the motor current."""
    m1, m2, k, c = p["motor_mass"], p["load_mass"], p["stiffness"], p["coupling_damping"]
    b1, b2, kf = p["motor_damping"], p["load_damping"], p["force_constant"]
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-k / m1, -(b1 + c) / m1, k / m1, c / m1],
            [0.0, 0.0, 0.0, 1.0],
            [k / m2, c / m2, -k / m2, -(c + b2) / m2],
        ]
    )
    return a, np.array([0.0, kf / m1, 0.0, 0.0])


def zoh(h: float, p: dict = DEFAULTS) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation over h (scipy's expm of the augmented matrix)."""
    a, b = state_matrices(p)
    block = expm(np.block([[a, b[:, None]], [np.zeros((1, 5))]]) * h)
    return block[:4, :4], block[:4, 4]


def motion_input(n: int, h: float = 0.01, offset: int = 0) -> list[float]:
    """Currents over steps of h that move the axis forward, let it stick (0.05 A, inside the static
    band), move it back and let it stick again: 0.3 s each, with a ripple while driving."""
    currents = []
    for k in range(offset, offset + n):
        t = k * h
        phase = int(t / 0.3) % 4
        drive = 1.2 + 0.3 * math.sin(2 * math.pi * 7.0 * t)
        currents.append((drive, 0.05, -drive, -0.05)[phase])
    return currents
