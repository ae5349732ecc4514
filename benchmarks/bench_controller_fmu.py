"""Real-time factor of `cosim run --controller-fmu` against the Python controller's loop, no logs.

    python benchmarks/bench_controller_fmu.py                 # paper, offset-free EOMPC, 5 repeats
    python benchmarks/bench_controller_fmu.py motor --repeats 9 --duration 25
    python benchmarks/bench_controller_fmu.py --set plant.parameters.internal_step=0.01   # a cheap plant

Exports the scenario's controller and builds its FMI 2.0 and 3.0 FMUs (timed), then runs the same
scenario, interleaved, with the Python controller and with each controller FMU: the real-time factor
is simulated seconds per wall second of the stepping loop, as the run summary reports it (median,
min, max over the repeats). Then where the time of one sample goes with the controller FMU: the
plant FMU's calls (read, set the current, doStep) replayed alone with the run's currents, the
controller FMU's calls (the summary's controller time), and the rest of the loop. The aim of the
issue is a real-time factor >= 2000 (5 us a sample at dt = 0.01 s).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from cosim import fmu as fmu_mod
from cosim import master, scenario
from cosim.export.fmu import build_controller_fmu
from cosim.export.generate import export_c


def build(s: scenario.Scenario, kind: str, out: Path) -> dict[int, Path]:
    start = time.perf_counter()
    exported = export_c(s, kind, out / "c")
    print(f"export_c: {time.perf_counter() - start:.2f} s ({exported.memory_bytes} bytes of static memory)")
    fmus = {}
    for version in (2, 3):
        start = time.perf_counter()
        fmus[version] = build_controller_fmu(exported, version, out / f"controller_fmi{version}.fmu")
        print(f"controller FMU, FMI {version}.0: built in {time.perf_counter() - start:.2f} s")
    return fmus


def report(label: str, values: list[float]) -> None:
    print(
        f"{label:28s} real-time factor median {statistics.median(values):7.0f}  min {min(values):7.0f}"
        f"  max {max(values):7.0f}  (n = {len(values)})"
    )


def plant_alone(s: scenario.Scenario, result: master.RunResult) -> float:
    """Wall time [s] a sample of the plant FMU alone (read, set the current, doStep), driven by the
    currents of `result`: the same trajectory, no controller."""
    prepared = master.prepare(s, logs=[])
    path, mapping, parameters = prepared.plant
    dt, currents = prepared.controller.dt, result.arrays["current"].tolist()
    with fmu_mod.Plant(path, mapping, parameters) as plant:
        start = time.perf_counter()
        for u in currents:
            plant.read()
            plant.set_input(u)
            plant.step(dt)
        return (time.perf_counter() - start) / len(currents)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", nargs="?", default="paper")
    parser.add_argument("--controller", default="offset-free-eompc", choices=("offset-free-eompc", "eompc"))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds a run (default 10)")
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="a scenario key")
    args = parser.parse_args()
    s = scenario.load(args.scenario, [f"duration={args.duration}", *args.sets])
    with tempfile.TemporaryDirectory(prefix="bench-controller-fmu-") as work:
        fmus = build(s, args.controller, Path(work))
        python: list[float] = []
        exported: dict[int, list[float]] = {2: [], 3: []}
        last = None
        for _ in range(args.repeats):
            python.append(master.run(s, kind=args.controller, logs=[]).summary.real_time_factor)
            for version, path in fmus.items():
                last = master.run(s, controller_fmu=path, logs=[])
                exported[version].append(last.summary.real_time_factor)
        print(f"{args.scenario} / {args.controller}, {s.duration:g} s simulated a run, no logs:")
        report("Python controller", python)
        for version, values in exported.items():
            report(f"controller FMU (FMI {version}.0)", values)
        assert last is not None
        per_sample = statistics.median(1.0 / f for f in exported[3]) * s.controller.model.dt
        plant = statistics.median(plant_alone(s, last) for _ in range(args.repeats))
        controller = last.summary.controller_time_s.median
        print(f"one sample with the controller FMU (FMI 3.0, median run): {per_sample * 1e6:.1f} us")
        print(f"  plant FMU alone (read, set the current, doStep; same trajectory): {plant * 1e6:.2f} us")
        print(f"  controller FMU (set, doStep, get), median: {controller * 1e6:.2f} us")
        print(f"  rest of the loop (arrays, timing): {(per_sample - plant - controller) * 1e6:.2f} us")
        print(f"  real-time factor of the plant FMU alone: {s.controller.model.dt / plant:.0f} (the aim: 2000)")


if __name__ == "__main__":
    main()
