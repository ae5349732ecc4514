"""Sweep throughput: runs per second per core for the `paper` scenario without logs, 1 and 2 workers.

    python benchmarks/bench_sweep.py                 # 3 repeats of 150 runs (noise seeds 1..150)
    python benchmarks/bench_sweep.py --runs 400 --repeats 5 --workers 1 2 4

"steady" counts the runs from the first result to the last (the workers are started and their FMU and
controller prepared); "whole" is the whole sweep() call: loading and checking every grid point,
starting the worker processes, the runs, the table and the plot. The aim is >= 20 runs/s per core.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from cosim.sweep import sweep


def once(runs: int, workers: int, out: Path) -> tuple[float, float]:
    """Runs per second (steady, whole) of one sweep."""
    arrivals: list[tuple[float, int]] = []

    def progress(done: int, failed: int, total: int) -> None:
        if done:
            arrivals.append((time.perf_counter(), done))

    start = time.perf_counter()
    result = sweep("paper", [], seeds=runs, workers=workers, out=out, progress=progress)
    whole = time.perf_counter() - start
    if result.failed:
        raise SystemExit(f"{result.failed} runs failed: {next(r['error'] for r in result.rows if r['error'])}")
    (t0, n0), (t1, n1) = arrivals[0], arrivals[-1]
    return (n1 - n0) / (t1 - t0), runs / whole


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=150, help="runs per sweep")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    per_core = {}
    with tempfile.TemporaryDirectory() as tmp:
        once(4, 1, Path(tmp) / "warm-up")  # build the FMU outside the measurement
        for workers in args.workers:
            rates = [once(args.runs, workers, Path(tmp) / f"w{workers}-{i}") for i in range(args.repeats)]
            steady = statistics.median(r[0] for r in rates)
            whole = statistics.median(r[1] for r in rates)
            per_core[workers] = steady / workers
            print(
                f"{workers} worker(s): steady {steady:6.1f} runs/s = {steady / workers:6.1f} runs/s/core;"
                f"  whole sweep() {whole:6.1f} runs/s  (median of {args.repeats} x {args.runs} runs)"
            )
    first = min(per_core)
    for workers in sorted(per_core):
        if workers != first:
            speedup = per_core[workers] * workers / (per_core[first] * first)
            print(f"speed-up {first} -> {workers} workers (steady): {speedup:.2f} (ideal {workers / first:.0f})")


if __name__ == "__main__":
    main()
