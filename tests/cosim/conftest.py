"""Fixtures for the cosim tests: a realistic synthetic run and a recorded .rrd of it."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.signals import RunInfo, Signals

DT = 0.01
N_MAX = 80


def synthetic_info(**changes: object) -> RunInfo:
    fields = dict(
        scenario="paper",
        controller="offset-free-eompc",
        dt=DT,
        fmu="linear_motor.fmu",
        n_max=N_MAX,
        scenario_toml=(
            '[plant]\nfmu = "linear_motor.fmu"\n\n[reference]\nmoves = [{ at = 0.4, to = 0.2, motion_time = 0.6 }]\n'
        ),
    )
    fields.update(changes)
    return RunInfo(**fields)  # type: ignore[arg-type]


def synthetic_run(n: int = 250, seed: int = 4, dt: float = DT, n_max: int = N_MAX) -> list[Signals]:
    """The paper's move as a smooth synthetic trajectory: rest, a 0.6 s move to 0.2 m at 0.4 s, noise.

    Absent signals are NaN (velocity throughout, the target and the estimate before the move), the
    plans have N_max + 1 and N_max values, and one sample in the middle has no plan at all.
    """
    rng = np.random.default_rng(seed)
    samples = []
    t_move, motion_time, target = 0.4, 0.6, 0.2
    for k in range(n):
        t = k * dt
        s_frac = np.clip((t - t_move) / motion_time, 0.0, 1.0)
        shape = s_frac**2 * (3 - 2 * s_frac)
        position = target * shape
        requested = t >= t_move
        ref = target if requested else 0.0
        remaining = max(0.0, t_move + motion_time - t) if requested else 0.0
        k_star = int(round(remaining / dt))
        horizon = max(k_star, 6) if requested else N_MAX
        current = float(np.clip(3.0 * np.sin(2 * np.pi * s_frac) * (0 < s_frac < 1) + 0.369 * s_frac, -3.0, 3.0))
        disturbance = 0.30 + 0.069 * np.sin(2 * np.pi * position / 0.03)
        future = t + np.arange(n_max + 1) * dt
        plan_position = target * np.clip((future - t_move) / motion_time, 0.0, 1.0) + rng.normal(0, 1e-7, n_max + 1)
        plan_current = current * np.exp(-np.arange(n_max) * dt * 3.0)
        if k == n // 2:
            plan_position, plan_current = np.empty(0), np.empty(0)
        samples.append(
            Signals(
                t=t,
                position_ref=ref,
                position_measured=position + rng.normal(0, 0.5e-6),
                position_true=position,
                velocity=float("nan"),
                current=current,
                current_min=-3.0,
                current_max=3.0,
                disturbance_acting=disturbance,
                disturbance_estimate=disturbance + rng.normal(0, 0.01) if requested else float("nan"),
                current_target=0.369 if requested else float("nan"),
                horizon=horizon,
                k_star=k_star,
                motion_time_remaining=remaining,
                solve_time_s=abs(rng.normal(2e-4, 5e-5)),
                qps=int(rng.integers(1, 4)),
                iterations=int(rng.integers(2, 30)),
                status="solved" if k % 97 else "max_iter",
                plan_position=plan_position,
                plan_current=plan_current,
            )
        )
    return samples


def record(path_stem: Path, samples: list[Signals], info: RunInfo, kinds=("rrd", "mcap"), summary=None, error=None):
    """Write `samples` through the recorders of `kinds`; the paths of the files written."""
    from cosim.recorders import open_recorders

    recorders = open_recorders(kinds, path_stem, info)
    try:
        for s in samples:
            for recorder in recorders:
                recorder.sample(s.t, s)
    finally:
        for recorder in recorders:
            recorder.close(summary=summary, error=error)
    return [path_stem.with_name(f"{path_stem.name}.{kind}") for kind in kinds]


@pytest.fixture(scope="session")
def synthetic() -> SimpleNamespace:
    """The synthetic-run helpers: `run(n)`, `info(**changes)`, `record(stem, samples, info, ...)`."""
    return SimpleNamespace(run=synthetic_run, info=synthetic_info, record=record)


@pytest.fixture(scope="session")
def recorded_rrd(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The .rrd of a real run: the `paper` scenario, the real FMU and controller."""
    from cosim import master, scenario

    stem = tmp_path_factory.mktemp("recorded") / "paper-offset-free-eompc"
    result = master.run(scenario.load("paper"), logs=["rrd"], out=stem)
    return Path(result.summary.logs["rrd"])
