"""The identification experiment: the FMU driven around a slow closed-loop triangle, plus a PRBS.

An axis with Coulomb friction and stick-slip is no linear system at standstill and at reversals, and
friction's sign is that of the velocity. So the experiment keeps the axis moving in a known direction
most of the time: a P(D) loop on the measured position follows a triangular position reference (from
the start, up to start + travel, down to start - travel, back, at `speed`), and a PRBS of +-amplitude
is added to the current it applies:

    u = e + kp (r - y_meas) - kd (y_meas[k] - y_meas[k-1]) / dt

The excitation varies the velocity around the ramp's, so the dynamics are excited while the friction
keeps its sign over each ramp; the fit uses the samples of one-direction motion only
(`cosim.identify_fit`). The measured position carries seeded white noise, like the real encoder. The
experiment stops with an `ExperimentError` as soon as the axis leaves the position band around its
start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.signal

from cosim.errors import FailureError
from cosim.fmu import Mapping, Plant

if TYPE_CHECKING:
    from cosim.identify import IdentifySettings

__all__ = ["ExperimentError", "Record", "run_experiment", "triangle", "prbs"]


class ExperimentError(FailureError):
    """The identification experiment failed on the FMU, e.g. the axis left its position band."""


@dataclass(frozen=True, eq=False)
class Record:
    """What the experiment recorded, one value per sample."""

    t: np.ndarray  # sample times [s]
    u: np.ndarray  # current applied (feedback plus excitation) [A]
    y: np.ndarray  # measured position (with the measurement noise) [m]
    excitation: np.ndarray  # the PRBS part of u [A]
    reference: np.ndarray  # the triangular position reference, relative to the start [m]


def prbs(n_samples: int, clock: int, rng: np.random.Generator) -> np.ndarray:
    """A +-1 maximum-length sequence (scipy), each bit held `clock` samples, from a seeded state."""
    bits_needed = -(-n_samples // clock)
    nbits = min(max(int(math.ceil(math.log2(bits_needed + 1))), 4), 32)
    state = rng.integers(0, 2, nbits)
    state[rng.integers(nbits)] = 1  # the all-zero state is the one state that does not run
    seq, _ = scipy.signal.max_len_seq(nbits, state=state, length=bits_needed)
    return np.repeat(2.0 * seq - 1.0, clock)[:n_samples]


def triangle(t: np.ndarray, travel: float, speed: float) -> np.ndarray:
    """0 at t = 0, up at `speed` to +travel, down to -travel, and so on; 0 everywhere when travel = 0."""
    if travel == 0.0:
        return np.zeros_like(t)
    phase = (t * speed / (4.0 * travel)) % 1.0
    shape = np.where(phase < 0.25, 4.0 * phase, np.where(phase < 0.75, 2.0 - 4.0 * phase, 4.0 * phase - 4.0))
    return np.asarray(travel * shape, dtype=float)


def run_experiment(
    path: Path, mapping: Mapping, dt: float, n_samples: int, parameters: dict[str, Any], s: IdentifySettings
) -> Record:
    """Drive the FMU along the reference with the excitation; what it did."""
    rng = np.random.default_rng(s.seed)
    excitation = s.amplitude * prbs(n_samples, max(1, round(s.clock / dt)), rng)
    noise = rng.normal(0.0, s.noise_std, n_samples)
    t = np.arange(n_samples) * dt
    reference = triangle(t, s.travel, s.speed)
    u = np.empty(n_samples)
    y = np.empty(n_samples)
    only_position = Mapping(mapping.input, mapping.position, velocity=None, disturbance=None)
    with Plant(path, only_position, parameters, instance_name="identify") as plant:
        start = plant.read().position
        previous = start + noise[0]

        def position_in_band() -> float:
            position = plant.read().position
            if abs(position - start) > s.band:
                raise ExperimentError(
                    f"the axis left the position band {start:g} +- {s.band:g} m at t = {plant.time:.2f} s "
                    f"(position {position:.6g} m): lower the amplitude, the travel or the speed, or raise kp, "
                    "the stabilising feedback gain"
                )
            return position

        for k in range(n_samples):
            y[k] = measured = position_in_band() + noise[k]
            u[k] = excitation[k] + s.kp * (start + reference[k] - measured) - s.kd * (measured - previous) / dt
            previous = measured
            plant.set_input(u[k])
            plant.step(dt)
        position_in_band()  # where the last current left the axis
    for arr in (t, u, y, excitation, reference):
        arr.setflags(write=False)
    return Record(t=t, u=u, y=y, excitation=excitation, reference=reference)
