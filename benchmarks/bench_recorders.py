"""Time the recorders: wall time per sample of a 60 s simulated run at 100 Hz, per recorder.

Prints median / p99 / max / mean wall time per sample for no recorder, each recorder alone and both,
the process CPU time per sample (all threads, with Rerun's encoder and writer threads, close
included), and the time of close(). The mean is what bounds the real-time factor: the writes happen
once per batch, so the median is the cost of buffering a sample and p99/max that of writing a batch.
The close of the Rerun recorder writes its file again with the RRD footer and merged chunks (see
cosim/recorders/rrd_rewrite.py). With --memory S, also the growth of the process's resident set per
1000 simulated seconds while each recorder alone writes S simulated seconds (without logs it is zero,
and it should stay near zero with them: neither recorder keeps anything per chunk in memory).

    python benchmarks/bench_recorders.py [--seconds 60] [--memory 1200] [--out DIR]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from process_memory import rss_mib

from cosim.recorders import open_recorders
from cosim.signals import RunInfo, Signals

DT = 0.01
N_MAX = 80


def synthetic_samples(n: int, seed: int = 1) -> list[Signals]:
    """Back-and-forth moves of 0.2 m with noise and full plans, as the master would hand them over."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        t = k * DT
        phase = (t % 2.0) / 2.0
        position = 0.1 - 0.1 * np.cos(2 * np.pi * phase)
        future = np.arange(N_MAX + 1) * DT
        out.append(
            Signals(
                t=t,
                position_ref=0.2 if phase >= 0.5 else 0.0,
                position_measured=position + rng.normal(0, 5e-7),
                position_true=position,
                velocity=float("nan"),
                current=float(np.sin(2 * np.pi * phase)),
                current_min=-3.0,
                current_max=3.0,
                disturbance_acting=0.3 + 0.07 * np.sin(position / 0.03),
                disturbance_estimate=0.3 + rng.normal(0, 0.01),
                current_target=0.369,
                horizon=80 - k % 60,
                k_star=60 - k % 60,
                motion_time_remaining=(60 - k % 60) * DT,
                solve_time_s=2e-4 + abs(rng.normal(0, 5e-5)),
                qps=2,
                iterations=int(rng.integers(2, 30)),
                status="solved",
                plan_position=position + 0.01 * np.sin(future + t),
                plan_current=np.cos(future[:N_MAX] + t),
            )
        )
    return out


def time_run(kinds: tuple[str, ...], samples: list[Signals], folder: Path) -> tuple[np.ndarray, float, float]:
    """Wall microseconds per sample, of close(), and process CPU microseconds per sample (all threads)."""
    info = RunInfo(scenario="bench", controller="synthetic", dt=DT, fmu="none", n_max=N_MAX)
    recorders = open_recorders(kinds, folder / ("-".join(kinds) or "none"), info)
    per_sample = np.empty(len(samples))
    clock = time.perf_counter_ns
    cpu_start = time.process_time_ns()
    for i, s in enumerate(samples):
        start = clock()
        for recorder in recorders:
            recorder.sample(s.t, s)
        per_sample[i] = clock() - start
    start = clock()
    for recorder in recorders:
        recorder.close(summary={"samples": len(samples)})
    cpu = (time.process_time_ns() - cpu_start) / 1e3 / len(samples)
    return per_sample / 1e3, (clock() - start) / 1e3, cpu


def memory_growth(kinds: tuple[str, ...], samples: list[Signals], seconds: float, folder: Path) -> float:
    """RSS growth in MiB per 1000 simulated seconds (a line fitted after the first fifth of the run),
    cycling through `samples` on an ever-increasing time."""
    info = RunInfo(scenario="bench", controller="synthetic", dt=DT, fmu="none", n_max=N_MAX)
    recorders = open_recorders(kinds, folder / ("memory-" + ("-".join(kinds) or "none")), info)
    n = int(round(seconds / DT))
    every = int(round(10.0 / DT))
    points = []
    for k in range(n):
        s = samples[k % len(samples)]
        for recorder in recorders:
            recorder.sample(k * DT, s)
        if k % every == 0:
            points.append((k * DT, rss_mib()))
    for recorder in recorders:
        recorder.close()
    t, mib = np.array(points).T
    after = t >= seconds / 5
    return float(np.polyfit(t[after], mib[after], 1)[0] * 1000)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per run")
    parser.add_argument("--memory", type=float, default=0.0, help="simulated seconds per memory run (0: none)")
    parser.add_argument("--out", type=Path, default=None, help="folder for the log files (default: a temporary one)")
    args = parser.parse_args()
    samples = synthetic_samples(int(round(args.seconds / DT)))
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        time_run(("rrd", "mcap"), samples[:200], folder / "warmup")  # imports, first-call costs
        print(f"{len(samples)} samples ({args.seconds:g} s simulated at {1 / DT:g} Hz), microseconds per sample")
        print(f"{'recorders':<10} {'median':>8} {'p99':>8} {'max':>9} {'mean':>8} {'cpu':>7} {'close':>9}  file sizes")
        for kinds in ((), ("rrd",), ("mcap",), ("rrd", "mcap")):
            us, close_us, cpu_us = time_run(kinds, samples, folder)
            sizes = ", ".join(
                f"{p.suffix} {p.stat().st_size / 1e6:.1f} MB"
                for p in sorted(folder.glob(("-".join(kinds) or "none") + ".*"))
            )
            print(
                f"{'+'.join(kinds) or 'none':<10} {statistics.median(us):8.1f} {np.percentile(us, 99):8.1f} "
                f"{us.max():9.1f} {us.mean():8.1f} {cpu_us:7.1f} {close_us:9.0f}  {sizes}"
            )
        if args.memory > 0:
            print(f"RSS growth, MiB per 1000 simulated seconds ({args.memory:g} s written by each recorder alone)")
            for kinds in ((), ("rrd",), ("mcap",)):
                print(f"{'+'.join(kinds) or 'none':<10} {memory_growth(kinds, samples, args.memory, folder):8.2f}")


if __name__ == "__main__":
    main()
