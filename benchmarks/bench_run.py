"""Real-time factor of whole runs, and memory over one simulated hour.

    python benchmarks/bench_run.py            # default run (motor), logs on vs off, repeated
    python benchmarks/bench_run.py --hour     # also one simulated hour with both logs: RSS over time

The real-time factor is simulated seconds per wall second of the stepping loop (FMU, controller,
recorders). The aim is >= 100 with both logs on. Memory is the process's resident set size, sampled
through the run's progress callback; "flat" means it stops growing after the first minutes. A
thread also samples it every 20 ms, for the peak while the logs are closed after the loop (the .rrd
is written again with its footer then, see cosim/recorders/rrd_rewrite.py).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import threading
import time
from pathlib import Path

from process_memory import rss_mib

from cosim import master, scenario


def rtf(repeats: int, logs: list[str] | None, out: Path) -> tuple[list[float], list[float]]:
    """Real-time factors of the loop (as the summary reports it) and of the whole call to run():
    the latter includes opening the FMU, preparing the controller and finalising the logs."""
    s = scenario.load("motor")
    loop, whole = [], []
    for i in range(repeats):
        start = time.perf_counter()
        result = master.run(s, logs=logs, out=out / f"run{i}")
        whole.append(result.summary.simulated_time_s / (time.perf_counter() - start))
        loop.append(result.summary.real_time_factor)
    return loop, whole


def report(label: str, values: list[float]) -> None:
    print(
        f"{label:34s} median {statistics.median(values):8.1f}  min {min(values):8.1f}  max {max(values):8.1f}"
        f"  (n = {len(values)})"
    )


def hour(out: Path) -> None:
    s = scenario.load("motor", ["duration=3600.0"])
    samples: list[tuple[int, float]] = []
    loop_done = threading.Event()
    peaks = {"loop": 0.0, "after": 0.0}  # the highest RSS during the loop and after it (closing the logs)
    stop = threading.Event()

    def watch() -> None:
        while not stop.wait(0.02):
            key = "after" if loop_done.is_set() else "loop"
            peaks[key] = max(peaks[key], rss_mib())

    def progress(done: int, total: int) -> None:
        samples.append((done, rss_mib()))
        if done == total:
            loop_done.set()

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    start = time.perf_counter()
    result = master.run(s, out=out / "hour", progress=progress)
    wall = time.perf_counter() - start
    stop.set()
    watcher.join()
    loop_wall = result.summary.simulated_time_s / result.summary.real_time_factor
    print(
        f"one simulated hour with both logs: wall {wall:.1f} s, real-time factor "
        f"{result.summary.real_time_factor:.0f} (loop {loop_wall:.1f} s, outside it {wall - loop_wall:.1f} s)"
    )
    for done, mib in samples[:: max(1, len(samples) // 10)] + samples[-1:]:
        print(f"  t = {done * s.controller.model.dt:7.0f} s   RSS {mib:7.1f} MiB")
    after_warmup = [m for d, m in samples if d * s.controller.model.dt >= 300]
    print(f"  RSS growth after t = 300 s: {after_warmup[-1] - after_warmup[0]:+.1f} MiB")
    print(
        f"  peak RSS: {peaks['loop']:.1f} MiB in the loop, {peaks['after']:.1f} MiB after it (closing the logs); "
        f"{rss_mib():.1f} MiB after the run"
    )
    for kind in ("rrd", "mcap"):
        written = result.summary.logs[kind]
        size = f"{Path(written).stat().st_size / 2**20:.1f} MiB" if written else "not written"
        print(f"  {kind}: {size}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--hour", action="store_true", help="also run one simulated hour with both logs")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        rtf(1, [], out)  # build the FMU and warm caches outside the measurement
        for label, logs in (("no logs", []), ("rrd + mcap", None), ("rrd only", ["rrd"]), ("mcap only", ["mcap"])):
            loop, whole = rtf(args.repeats, logs, out)
            report(f"loop RTF, {label}", loop)
            report(f"whole run() RTF, {label}", whole)
        if args.hour:
            hour(out)


if __name__ == "__main__":
    main()
