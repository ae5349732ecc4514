"""Time the exported C controller step against the Python step, on the same recorded inputs, in one run.

For each scenario (default: paper and motor) and EOMPC kind: a closed-loop `cosim run` with the
Python controller records the measured position, the set point and K* of every sample; then
- the Python step (``Controller.step``, the fast path) replays them `--repeat` times, each step timed
  with perf_counter;
- the exported C step (``cosim export``, compiled -O2 with benchmarks/c/bench_step.c) replays them
  `--c-repeat` times, each step timed with CLOCK_MONOTONIC inside the C driver;
and prints median, p99 and max (microseconds) of both, with the largest current difference. The C
driver runs at real-time priority (``chrt --fifo 50``) when it may, as on a drive; on a virtual
machine single steps are still interrupted now and then (a 5-130 us max from run to run), so it also
prints the largest per-sample minimum over the replays (the worst step's own cost) and the machine's
control: a 0.5 us busy wait after every step, timed the same way, which meets the same interruptions
(its maximum is the machine's, not the step's).

    python benchmarks/bench_export.py [--scenario paper --scenario motor] [--repeat 3] [--c-repeat 40]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import controller as ctl
from cosim import master
from cosim import scenario as sc
from cosim.export.binding import CFLAGS, daqp_objects
from cosim.export.generate import export_c
from models.build import find_compiler

DRIVER = Path(__file__).resolve().parent / "c" / "bench_step.c"


def stats(label: str, seconds: np.ndarray) -> str:
    us = seconds * 1e6
    return f"  {label:<28} median {np.median(us):7.2f} us  p99 {np.percentile(us, 99):7.2f} us  max {us.max():8.2f} us"


def recorded(scenario: sc.Scenario, kind: str) -> np.ndarray:
    """(samples, 3): the measured position, the set point and K* of a closed-loop run."""
    a = master.run(scenario, kind=kind, logs=[]).arrays
    return np.column_stack([a["position_measured"], a["position_ref"], a["k_star"]])


def python_times(scenario: sc.Scenario, kind: str, rows: np.ndarray, repeat: int) -> tuple[np.ndarray, np.ndarray]:
    ctrl = master.build_controller(scenario, kind)
    times, currents = [], []
    for _ in range(repeat):
        ctrl.reset(rows[:1, 0])
        for y, y_ref, k_star in rows:
            ref = ctl.Reference(np.array([y_ref]), int(k_star))
            tic = time.perf_counter()
            step = ctrl.step(np.array([y]), ref)
            times.append(time.perf_counter() - tic)
            currents.append(step.u[0])
    return np.array(times), np.array(currents)


def c_times(
    scenario: sc.Scenario, kind: str, rows: np.ndarray, repeat: int, work: Path
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The C step's times [s] and currents [A] over `repeat` replays of `rows`, and the times [s] of
    the machine's control after each step (bench_step.c)."""
    export = export_c(scenario, kind, work / f"{scenario.name}-{kind}")
    binary = work / f"bench-{scenario.name}-{kind}"
    command = [*find_compiler(), *CFLAGS, "-o", str(binary), str(DRIVER)]
    command += [f"-I{export.dir / d}" for d in export.include_dirs]
    command += [str(export.dir / s) for s in export.sources if s.parts[0] != "daqp"]
    command += [str(o) for o in daqp_objects(export, find_compiler(), CFLAGS)] + ["-lm"]
    subprocess.run(command, check=True)
    inputs = work / f"inputs-{scenario.name}-{kind}.bin"
    np.concatenate([[float(len(rows))], rows.ravel()]).astype(np.float64).tofile(inputs)
    done = subprocess.run(
        [*_realtime(), str(binary), str(inputs), str(repeat)], check=True, capture_output=True, text=True
    )
    values = np.loadtxt(done.stdout.splitlines())
    print(
        f"  C step memory: {export.memory_bytes / 1e6:.2f} MB at eompc_create, tables {export.table_bytes / 1e6:.2f} MB"
    )
    return values[:, 0] * 1e-9, values[:, 1], values[:, 2] * 1e-9


def _realtime() -> list[str]:
    """``chrt --fifo 50`` when this process may use it, else nothing."""
    try:
        subprocess.run(["chrt", "--fifo", "50", "true"], check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        return []
    return ["chrt", "--fifo", "50"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", help="built-in scenario (repeatable; default paper, motor)")
    parser.add_argument("--kind", action="append", help="controller kind (default: offset-free-eompc, eompc)")
    parser.add_argument("--repeat", type=int, default=3, help="Python replays of the run")
    parser.add_argument("--c-repeat", type=int, default=40, help="C replays of the run")
    parser.add_argument("--set", action="append", default=[], help="scenario override, e.g. moves.0.motion_time=0.2")
    args = parser.parse_args()
    print(f"python {sys.version.split()[0]}, {time.strftime('%Y-%m-%d %H:%M')}")
    with tempfile.TemporaryDirectory(prefix="bench-export-") as tmp:
        for name in args.scenario or ["paper", "motor"]:
            scenario = sc.load(name, overrides=args.set)
            for kind in args.kind or ["offset-free-eompc", "eompc"]:
                rows = recorded(scenario, kind)
                print(f"{name} / {kind}: {len(rows)} samples")
                py_t, py_u = python_times(scenario, kind, rows, args.repeat)
                c_t, c_u, control = c_times(scenario, kind, rows, args.c_repeat, Path(tmp))
                print(stats(f"Python step (x{args.repeat})", py_t))
                print(stats(f"C step (x{args.c_repeat})", c_t))
                print(stats("machine control (0.5 us wait)", control))
                own = c_t.reshape(args.c_repeat, len(rows)).min(axis=0)
                print(f"  C step, worst sample's own cost (min over the replays): {own.max() * 1e6:.2f} us")
                for label, t in (("C steps", c_t), ("controls", control)):
                    slow = int(np.count_nonzero(t > 50e-6))
                    print(f"  {label} over 50 us: {slow} of {t.size}; p99.9 {np.percentile(t, 99.9) * 1e6:.2f} us")
                print(f"  C driver priority: {' '.join(_realtime()) or 'normal (chrt not permitted)'}")
                du = np.abs(np.resize(py_u, c_u.size) - c_u).max()
                print(f"  speed-up (median) {np.median(py_t) / np.median(c_t):.1f}x, max |u_C - u_Python| {du:.2e} A")


if __name__ == "__main__":
    main()
