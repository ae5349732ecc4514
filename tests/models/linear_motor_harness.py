"""The linear motor's input, outputs and cogging reference for the tests (the driver is fmu_harness.Sim)."""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np
from fmu_harness import VERSIONS
from fmu_harness import Sim as _Sim
from scipy.linalg import expm

from models import build as models_build

__all__ = [
    "DAMPING",
    "FRICTION",
    "INPUT",
    "KF",
    "LEAST_TRAVEL",
    "MASS",
    "OUTPUTS",
    "POSITIONS",
    "VERSIONS",
    "Sim",
    "cogging_table",
    "motion_input",
    "states",
    "table_cogging",
    "zoh",
]

INPUT = "u"
OUTPUTS = ("position", "velocity", "disturbance", "cogging", "stuck")
FRICTION = "friction_model"  # the parameter that selects the friction model
Sim = partial(_Sim, input_name=INPUT, outputs=OUTPUTS)
"""A linear-motor FMU instance: Sim(unzip_dir, description, version)."""

MASS, DAMPING, KF = 5.0, 92.5, 20.93  # the default parameters (README.md)
POSITIONS = (0,)  # the positions among `states`
LEAST_TRAVEL = 0.01  # m that the exact-solution tests' input moves the carriage at least


def states(s) -> np.ndarray:
    """(position, velocity), the state of `zoh`."""
    return np.array([s.get("position"), s.get("velocity")])


def zoh(h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of m x'' = Kf u - b x' over h."""
    a = np.array([[0.0, 1.0], [0.0, -DAMPING / MASS]])
    b = np.array([[0.0], [KF / MASS]])
    block = expm(np.block([[a, b], [np.zeros((1, 3))]]) * h)
    return block[:2, :2], block[:2, 2]


def motion_input(n: int, offset: int = 0) -> list[float]:
    """Currents, one per step, that move, stop, stick and reverse the carriage (physical friction)."""
    return [1.2 * math.sin(0.11 * (k + offset)) + 0.25 * math.sin(0.53 * (k + offset)) for k in range(n)]


def cogging_table() -> tuple[list[float], list[float]]:
    """The shipped cogging table (the CSV, read independently of the build's reader)."""
    path = Path(models_build.__file__).parent / "linear_motor" / "cogging.csv"
    rows = [line.split(",") for line in path.read_text().splitlines() if line and not line.startswith("#")]
    return [float(r[0]) for r in rows[1:]], [float(r[1]) for r in rows[1:]]


def table_cogging(x: float, period: float = 0.03, scale: float = 1.0) -> float:
    """Periodic linear interpolation of the table, the reference the FMU must reproduce."""
    xs, ys = cogging_table()
    xi = math.fmod(x, period)
    if xi < 0:
        xi += period
    return scale * float(np.interp(xi * xs[-1] / period, xs, ys))
