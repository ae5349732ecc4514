"""Sweeps: a grid of co-simulations (scenario keys x noise seeds x controllers), run on local worker
processes or a Dask cluster, one row per run appended to `results.csv` as it arrives, plots next to it.

    result = sweep("paper", ["moves.0.motion_time=0.15:1.0:0.05"], seeds=3, out=Path("sweep-T"))

The parts, one module each: `grid` (the axes and the runs, each scenario loaded before the first run),
`worker` (one run in a worker's session), `executors` (local processes or Dask), `table` (results.csv,
sweep.json and the flattened summaries) and `plots`.

Started again with the same output folder, a sweep skips the run ids already in `results.csv`. A run
that fails is a row with status "failed" and its error; the sweep goes on.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.outputs import writable_folder
from cosim.sweep.errors import RunsFailed, SweepError
from cosim.sweep.executors import Executor, executor
from cosim.sweep.grid import MAX_RUNS, Axis, Run, fixed_values, grid, parse_vary, run_id
from cosim.sweep.plots import MOTION_TIME_KEY, time_optimal_limit, write_figures
from cosim.sweep.table import MANIFEST, RESULTS, TIMING_COLUMNS, Table, check_manifest, columns, figure_columns, flatten
from cosim.sweep.worker import Task

__all__ = [
    "sweep",
    "SweepResult",
    "SweepError",
    "RunsFailed",
    "Progress",
    "Axis",
    "Run",
    "grid",
    "parse_vary",
    "run_id",
    "flatten",
    "figure_columns",
    "time_optimal_limit",
    "write_figures",
    "RESULTS",
    "MANIFEST",
    "MOTION_TIME_KEY",
    "MAX_RUNS",
    "TIMING_COLUMNS",
]

Progress = Callable[[int, int, int], None]  # (runs done, of which failed, runs to do)


@dataclass(frozen=True)
class SweepResult:
    out: Path  # the output folder
    table: Path  # results.csv
    rows: list[dict[str, Any]]  # every run of the grid, in grid order (earlier sweeps' rows included)
    executed: int  # runs done by this call
    skipped: int  # runs found in the table already
    failed: int  # rows with status "failed" (all of them, not only this call's)
    figures: list[Path] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready data (paths as strings)."""
        return {
            "out": str(self.out),
            "table": str(self.table),
            "executed": self.executed,
            "skipped": self.skipped,
            "failed": self.failed,
            "figures": [str(p) for p in self.figures],
            "rows": self.rows,
        }


def sweep(
    scenario: str | Path,
    vary: Sequence[str],
    *,
    seeds: int | None = None,
    controllers: Sequence[str] | None = None,
    overrides: Sequence[str] = (),
    workers: int | None = None,
    scheduler: Any = None,
    out: Path = Path("sweep"),
    progress: Progress | None = None,
) -> SweepResult:
    """Run the grid `vary` x `seeds` x `controllers` on `scenario` (a built-in name or a file, with the
    `overrides` applied to every run) and write `out/results.csv` and the plots.

    `workers`: local worker processes (default: one per core); `scheduler`: a Dask scheduler address,
    Client or cluster instead. `progress(done, failed, total)` is called as runs arrive, `total` being
    the runs this call has to do (those already in the table are skipped).
    """
    axes, runs = grid(scenario, vary, seeds=seeds, controllers=controllers, overrides=overrides)
    cluster = _connect(scheduler) if scheduler is not None else None  # before any file is written
    try:
        out = writable_folder(Path(out), "--out")
        check_manifest(out, str(scenario), runs[0].scenario, fixed_values(overrides), [a.key for a in axes])
        _build_plants(runs)
        moves = max(len(r.scenario.moves) for r in runs)
        table = Table(out / RESULTS, columns([a.key for a in axes], moves))
        todo = [r for r in runs if r.run_id not in table.done]
        try:
            done = _execute(todo, table, cluster, workers, progress)
        finally:
            table.close()
    finally:
        if cluster is not None:
            cluster.close()
    rows = [table.done[r.run_id] for r in runs]
    failed = sum(r["status"] != "ok" for r in rows)
    return SweepResult(out, table.path, rows, done, len(runs) - len(todo), failed, write_figures(rows, axes, out))


def _execute(
    todo: list[Run], table: Table, cluster: Executor | None, workers: int | None, progress: Progress | None
) -> int:
    """Run `todo` on `cluster`, else on local workers, appending each outcome to `table` as it arrives;
    the number of runs done."""
    done = failed = 0
    if progress is not None:
        progress(0, 0, len(todo))
    if not todo:
        return 0
    by_id = {r.run_id: r for r in todo}
    runner = cluster or executor(workers, None)
    try:
        for outcome in runner.run(Task(r.run_id, r.scenario, r.controller) for r in todo):
            run = by_id[outcome.run_id]
            table.append(
                {
                    "run_id": run.run_id,
                    **run.varied,
                    "controller": run.controller,
                    "seed": run.seed,
                    "status": outcome.status,
                    "error": outcome.error,
                    **outcome.figures,
                }
            )
            done += 1
            failed += outcome.status != "ok"
            if progress is not None:
                progress(done, failed, len(todo))
    finally:
        if runner is not cluster:
            runner.close()
    return done


def _build_plants(runs: list[Run]) -> None:
    """Build each built-in FMU once here, so that the workers do not all build it at the same time."""
    from cosim import master

    plants = {
        (r.scenario.plant.fmu, r.scenario.plant.fmi_version): r.scenario for r in runs if r.scenario.builtin_plant
    }
    for scenario in plants.values():
        master.plant_path(scenario)


SCHEDULER_TIMEOUT_S = 5.0
"""How long a sweep waits for a `--scheduler` to answer before it gives up (Dask's own default: 30 s)."""


def _connect(scheduler: Any) -> Executor:
    """The Dask executor of `scheduler`, connected before any file is written: an address that does
    not answer, or answers but is no Dask scheduler, fails in seconds with one line."""
    if not isinstance(scheduler, str):
        return executor(None, scheduler)  # a Client or a cluster object: the caller's, connected already
    _reach_scheduler(scheduler)
    import dask
    import distributed  # noqa: F401  # its defaults in dask.config before the `set` (which restores on exit)

    try:
        with dask.config.set({"distributed.comm.timeouts.connect": f"{SCHEDULER_TIMEOUT_S:g}s"}):
            return executor(None, scheduler)
    except Exception as exc:  # distributed raises OSError, TimeoutError, or whatever a peer's bytes cause
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SweepError(
            f"--scheduler {scheduler}: no Dask scheduler answers there ({type(exc).__name__}: {reason}); "
            "expected a running Dask scheduler at that address"
        ) from None


def _reach_scheduler(address: str) -> None:
    """A TCP connection to a tcp://HOST:PORT (or HOST:PORT) scheduler: an unreachable address fails
    in seconds. Other protocols are left to Dask."""
    import socket

    scheme, sep, rest = address.partition("://")
    if sep and scheme != "tcp":
        return
    host, colon, port = (rest if sep else address).rpartition(":")
    if not colon or not port.isdigit() or not host:
        raise SweepError(f"--scheduler {address!r}: expected tcp://HOST:PORT, for example tcp://10.0.0.5:8786")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=SCHEDULER_TIMEOUT_S).close()
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else exc.strerror or str(exc)
        raise SweepError(
            f"--scheduler {address}: cannot connect ({reason} within {SCHEDULER_TIMEOUT_S:g} s); "
            "expected a running Dask scheduler at that address"
        ) from None
