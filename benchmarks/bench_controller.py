"""Time a full control step (estimator, target, horizon search, QP) on the paper scenario.

Replays Section V of the paper: the paper's identified model as the plant, the paper-style input
disturbance of docs/conventions.md §4 d = 0.30 dir + 0.1 A cogging (30 mm period, d(0.2 m, +) = 0.369 A; dir flips once
the carriage has travelled 1 mm against it, as the plant FMU's paper friction model),
0.5 um measurement noise, y_ref = 0.2 m requested at 0.4 s in 0.6 s, 2.5 s. For each controller
it prints the wall time of ``Controller.step`` as median, p99 and max (microseconds), and, in the
same run, two baselines: the same controller solved naively (the condensed QP handed to OSQP and
set up from scratch every sample) and a plain dense active-set solve (DAQP ``solve``, set up and
factorised every sample, no closed-form shortcut). Then the construction times: make_controller per
kind and backend, and the prediction maps of every horizon against building each N step by step.

    python benchmarks/bench_controller.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
from controller_baselines import rebuild_every_sample, stepwise_maps

import controller as ctl
from controller.base import resolve_bounds
from controller.prediction import Predictor

DT = 0.01
DURATION = 2.5
MOVES = (ctl.Move(request_time=0.4, target=0.2, motion_time=0.6),)
NOISE = 0.5e-6
COGGING_PHASE = np.arcsin(0.69) - 2.0 * np.pi * 0.2 / 0.03

CONFIGS = (  # (label, backend, QPs set up again at every solve)
    ("prepared", "fast", False),
    ("prepared", "daqp", False),
    ("prepared", "osqp", False),
    ("baseline: naive OSQP, set up every sample", "osqp", True),
    ("baseline: dense DAQP, set up every sample", "daqp", True),
)


def disturbance(y: float, direction: float) -> float:
    return 0.30 * direction + 0.1 * np.sin(2.0 * np.pi * y / 0.03 + COGGING_PHASE)


def settings(kind: str, backend: str) -> ctl.ControllerSettings:
    """The paper's settings: its estimator gain for the offset-free kinds (EOMPC places its own)."""
    gain = ctl.EstimatorSettings(gain=ctl.PAPER_ESTIMATOR_GAIN) if kind != "eompc" else ctl.EstimatorSettings()
    return ctl.ControllerSettings(estimator=gain, backend=backend)


def replay(kind: str, backend: str, rebuild: bool, seed: int = 0) -> dict:
    ctrl = ctl.make_controller(kind, ctl.PAPER_MODEL, settings(kind, backend))
    if rebuild:
        rebuild_every_sample(ctrl)
    A, B, C = ctl.PAPER_MODEL.A, ctl.PAPER_MODEL.B, ctl.PAPER_MODEL.C
    rng = np.random.default_rng(seed)
    n_steps = int(round(DURATION / DT))
    refs = [ctl.reference_at(MOVES, k * DT, DT, np.zeros(1)) for k in range(n_steps)]
    noise = NOISE * rng.standard_normal(n_steps)
    x = np.zeros(2)
    direction, extreme = 1.0, 0.0  # the furthest point reached along the held direction
    times = np.empty(n_steps)
    ys, us, ns, qps = np.empty(n_steps), np.empty(n_steps), np.empty(n_steps, int), np.empty(n_steps, int)
    ctrl.reset([0.0])
    gc.collect()
    for k in range(n_steps):
        y = float(C[0] @ x)
        meas = np.array([y + noise[k]])
        t0 = time.perf_counter_ns()
        step = ctrl.step(meas, refs[k])
        times[k] = time.perf_counter_ns() - t0
        extreme = max(extreme, y) if direction > 0 else min(extreme, y)
        if direction * (extreme - y) >= 1e-3:  # 1 mm back, as the plant FMU's direction_hysteresis
            direction, extreme = -direction, y
        u = float(step.u[0])
        x = A @ x + B[:, 0] * (u + disturbance(y, direction))
        ys[k], us[k], ns[k], qps[k] = y, u, step.n, step.qps
    us_ = times / 1e3
    return dict(
        median=np.median(us_),
        p99=np.percentile(us_, 99),
        max=us_.max(),
        energy=float(np.sum(us**2)),
        err_1s=abs(ys[int(round(1.0 / DT))] - 0.2),
        rms_end=float(np.sqrt(np.mean((ys[-100:] - 0.2) ** 2))),
        ns=ns,
        us=us,
        qps_max=int(qps.max()),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="replays per configuration; the best median is shown")
    args = parser.parse_args()
    print(f"paper scenario, {int(DURATION / DT)} samples, times of Controller.step in microseconds")
    header = (
        f"{'controller':<18} {'solver':<44} {'median':>8} {'p99':>8} {'max':>8} {'E [A^2]':>8} {'|e|(1s)':>9} "
        f"{'rms end':>8} {'QPs max':>7}"
    )
    print(header)
    print("-" * len(header))
    for kind in ctl.KINDS:
        reference = None
        for label, backend, rebuild in CONFIGS:
            best = None
            for _ in range(args.repeat):
                res = replay(kind, backend, rebuild)
                if best is None or res["median"] < best["median"]:
                    best = res
            if reference is None:
                reference = best
            agree = np.array_equal(best["ns"], reference["ns"]) and np.max(np.abs(best["us"] - reference["us"])) < 1e-6
            name = f"{backend} ({label})" if label == "prepared" else label
            print(
                f"{kind:<18} {name:<44} {best['median']:8.1f} {best['p99']:8.1f} {best['max']:8.1f} "
                f"{best['energy']:8.2f} {best['err_1s'] * 1e3:7.3f}mm {best['rms_end'] * 1e6:6.2f}um "
                f"{best['qps_max']:7d}{'' if agree else '  (differs from fast!)'}"
            )
    print("target for offset-free EOMPC (fast): median <= 20 us, p99 <= 200 us, max <= 2000 us")
    stick_slip()
    construction()


def stick_slip(runs: int = 5) -> None:
    """Controller.step of offset-free EOMPC with the friction model (controller.friction), timed inside
    co-simulation runs of the `motor` scenario (the real FMU), all samples of `runs` noise seeds."""
    from cosim import master, scenario

    times = np.concatenate(
        [
            master.run(scenario.load("motor", [f"noise.seed={seed}"]), logs=[]).arrays["controller_time_s"]
            for seed in range(1, runs + 1)
        ]
    )
    t = times * 1e6
    print(
        f"offset-free-eompc  fast, friction model, motor scenario ({t.size} steps)"
        f"{np.median(t):8.1f} {np.percentile(t, 99):8.1f} {t.max():8.1f}"
    )


def _ms(times: list[float]) -> str:
    t = 1e3 * np.array(times)
    return f"{np.median(t):8.1f} {np.percentile(t, 99):8.1f} {t.max():8.1f}"


def construction(repeat: int = 20) -> None:
    """make_controller per kind and backend, and the prediction maps of every horizon N_min..N_max
    cut from one Predictor against the baseline that simulates each N step by step."""
    print(f"\nconstruction, milliseconds over {repeat} builds")
    header = f"{'controller':<18} {'what':<44} {'median':>8} {'p99':>8} {'max':>8}"
    print(header)
    print("-" * len(header))
    for kind in ctl.KINDS:
        for backend in ("fast", "osqp"):
            kind_settings = settings(kind, backend)
            times = []
            for _ in range(repeat):
                start = time.perf_counter()
                ctl.make_controller(kind, ctl.PAPER_MODEL, kind_settings)
                times.append(time.perf_counter() - start)
            print(f"{kind:<18} {'make_controller, ' + backend:<44} {_ms(times)}")
    ctrl = ctl.make_controller("offset-free-eompc", ctl.PAPER_MODEL, ctl.ControllerSettings())
    aug, target, layout, bounds = ctrl.aug, ctrl.target, ctrl.layout, resolve_bounds(ctrl.model, ctrl.settings)
    n_min, n_max = ctrl.settings.n_min, ctrl.n_max
    horizons = range(n_min, n_max + 1)

    def predictor_maps() -> None:
        predictor = Predictor(aug, target, layout, bounds, n_max)
        for N in horizons:
            predictor.maps(N)

    def stepwise() -> None:
        for N in horizons:
            stepwise_maps(aug, target, layout, bounds, N, n_max)

    for name, build in (
        ("maps of N = N_min..N_max: Predictor", predictor_maps),
        ("baseline: step-by-step per N", stepwise),
    ):
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            build()
            times.append(time.perf_counter() - start)
        print(f"{'offset-free-eompc':<18} {name:<44} {_ms(times)}")


if __name__ == "__main__":
    main()
