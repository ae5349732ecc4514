"""Real-time factor of `cosim run --controller-fmu` (the C loop and the Python loop) against the Python
controller's loop, no logs.

    python benchmarks/bench_controller_fmu.py                 # paper, offset-free EOMPC, 5 repeats
    python benchmarks/bench_controller_fmu.py motor --repeats 9 --duration 25
    python benchmarks/bench_controller_fmu.py --set plant.parameters.internal_step=1e-4   # the former plant default

Exports the scenario's controller and builds its FMI 2.0 and 3.0 FMUs (timed), then runs the same
scenario, interleaved, with the Python controller and with each controller FMU through the C loop
(`cosim.cloop`, what `cosim run --controller-fmu FILE --no-logs` runs) and through the Python loop
(COSIM_LOOP=python, what runs with logs): the real-time factor is simulated seconds per wall second
of the stepping loop, as the run summary reports it (median, min, max over the repeats). Then where
the time of one sample goes: the plant FMU's calls (read, set the current, doStep) replayed alone
from Python with the run's currents, the controller FMU's calls (the summary's controller time, timed
in C by the C loop), and the rest. The aim of the issue is a real-time factor >= 2000 (5 us a sample
at dt = 0.01 s). The machine's load (`os.getloadavg`) is printed with the figures.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from cosim import cloop, master, scenario
from cosim import fmu as fmu_mod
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
        f"{label:33s} real-time factor median {statistics.median(values):7.0f}  min {min(values):7.0f}"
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
        figures = measure(s, args.controller, fmus, args.repeats)
        load = " / ".join(f"{x:.2f}" for x in os.getloadavg())
        print(f"{args.scenario} / {args.controller}, {s.duration:g} s simulated a run, no logs (load {load}):")
        for label, values in figures.items():
            if label != "last":
                report(label, values)
        breakdown(s, figures, args.repeats)


def measure(s: scenario.Scenario, kind: str, fmus: dict[int, Path], repeats: int) -> dict[str, Any]:
    """Real-time factors by loop, interleaved over the repeats; "last": the last C-loop run (FMI 3.0)."""
    figures: dict[str, Any] = {"Python controller": []}
    for version in fmus:
        figures[f"controller FMU {version}.0, C loop"] = []
        figures[f"controller FMU {version}.0, Python loop"] = []
    for _ in range(repeats):
        figures["Python controller"].append(master.run(s, kind=kind, logs=[]).summary.real_time_factor)
        for version, path in fmus.items():
            for loop, label in (("c", "C loop"), ("python", "Python loop")):
                os.environ["COSIM_LOOP"] = loop
                calls = cloop.calls
                result = master.run(s, controller_fmu=path, logs=[])
                assert (cloop.calls > calls) == (loop == "c"), f"COSIM_LOOP={loop}: the wrong loop ran"
                figures[f"controller FMU {version}.0, {label}"].append(result.summary.real_time_factor)
                if loop == "c":
                    figures["last"] = result
    os.environ.pop("COSIM_LOOP", None)
    return figures


def breakdown(s: scenario.Scenario, figures: dict[str, Any], repeats: int) -> None:
    last: master.RunResult = figures["last"]
    dt = s.controller.model.dt
    per_sample = statistics.median(1.0 / f for f in figures["controller FMU 3.0, C loop"]) * dt
    plant = statistics.median(plant_alone(s, last) for _ in range(repeats))
    controller = last.summary.controller_time_s.median
    print(f"one sample in the C loop (FMI 3.0, median run): {per_sample * 1e6:.2f} us")
    print(f"  controller FMU (set, doStep, get; timed in C), median: {controller * 1e6:.2f} us")
    print(f"  the rest (plant FMU calls, the loop itself): {(per_sample - controller) * 1e6:.2f} us")
    print(f"plant FMU alone, driven from Python (read, set the current, doStep): {plant * 1e6:.2f} us a sample")


if __name__ == "__main__":
    main()
