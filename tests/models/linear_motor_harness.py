"""The linear motor's input, outputs and cogging reference for the tests (the driver is fmu_harness.Sim)."""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np
from fmu_harness import VERSIONS
from fmu_harness import Sim as _Sim

from models import build as models_build

__all__ = ["INPUT", "OUTPUTS", "VERSIONS", "Sim", "cogging_table", "table_cogging"]

INPUT = "u"
OUTPUTS = ("position", "velocity", "disturbance", "cogging", "stuck")
Sim = partial(_Sim, input_name=INPUT, outputs=OUTPUTS)
"""A linear-motor FMU instance: Sim(unzip_dir, description, version)."""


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
