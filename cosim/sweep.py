"""Sweeps: a grid of co-simulations (scenario keys x noise seeds x controllers), run on local worker
processes or a Dask cluster, one row per run appended to `results.csv` as it arrives, plots next to it.

    result = sweep("paper", ["moves.0.motion_time=0.15:1.0:0.05"], seeds=3, out=Path("sweep-T"))

The grid: each `vary` item is `key=start:stop:step` (stop included; the points are computed in decimal,
so 0.15:1.0:0.05 gives exactly the 18 numbers 0.15, 0.2, ..., 1.0) or `key=v1,v2,...` (TOML values, a
bare word is a string). Seed i of K sets `noise.seed=i` (i = 1..K). Every grid point's scenario is
loaded before the first run starts, so a bad key or value fails at once with its ScenarioError.

Execution goes through one small executor layer (`_LocalExecutor`, `_DaskExecutor`): both send the
same `_run_task` to a worker, which keeps one `master.Session` per thread (FMU extracted and loaded
once, reset between runs) and closes it when the worker stops, removing the extracted FMU.

A run's id is a stable hash of its overrides, seed and controller; started again with the same output
folder, a sweep skips the ids already in `results.csv`. A run that fails is a row with status
"failed" and its error; the sweep goes on.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import re
import threading
import tomllib
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, fields
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

from cosim import scenario as scenario_mod
from cosim.errors import FailureError, InputError
from cosim.scenario import KINDS, Scenario, ScenarioError
from cosim.summary import MoveSummary, RunSummary, Timing

Progress = Callable[[int, int, int], None]  # (runs done, of which failed, runs to do)

RESULTS = "results.csv"
MANIFEST = "sweep.json"
MOTION_TIME_KEY = "moves.0.motion_time"
# Columns that change from one execution to the next (wall-clock measurements).
TIMING_COLUMNS = (
    "controller_time_s_median",
    "controller_time_s_p99",
    "controller_time_s_max",
    "real_time_factor",
    "wall_time_s",
)
_ID_COLUMNS = ("run_id", "controller", "seed", "status", "error")
# Fields of the summary that are columns already, or not figures of the run.
_NOT_FIGURES = {"scenario", "controller", "fmu", "status", "error", "logs"}


class SweepError(InputError):
    """A sweep that cannot start: a bad --vary item, or an output folder of another sweep."""


class SweepFailed(FailureError):
    """The sweep stopped (a worker process died); the rows written so far stay, start it again to resume."""


# --------------------------------------------------------------------------------------------------
# The grid


@dataclass(frozen=True)
class Axis:
    key: str  # dotted scenario key, e.g. moves.0.motion_time
    values: tuple[Any, ...]  # TOML values (int, float, str, bool, list)


@dataclass(frozen=True)
class Run:
    run_id: str
    varied: dict[str, Any]  # the grid point: value by key
    seed: int  # the noise seed of the run's scenario
    controller: str
    overrides: tuple[str, ...]  # applied to the base scenario, in order
    scenario: Scenario  # loaded and validated


def parse_vary(item: str) -> Axis:
    """`key=start:stop:step` or `key=v1,v2,...` as an axis of the grid."""
    key, sep, raw = item.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key or not raw:
        raise SweepError(
            f"bad --vary {item!r}: expected key=start:stop:step or key=v1,v2,... "
            f"for example moves.0.motion_time=0.15:1.0:0.05"
        )
    parts = raw.split(":")
    if len(parts) > 1 and all(_number(p) is not None for p in parts):
        if len(parts) != 3:
            raise SweepError(f"bad --vary {item!r}: a range is start:stop:step, found {len(parts)} numbers")
        return Axis(key, _range(item, *parts))
    return Axis(key, tuple(_values(raw)))


def _number(text: str) -> Decimal | None:
    text = text.strip()
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    try:
        return Decimal(text.replace("_", ""))
    except InvalidOperation:
        return None


def _range(item: str, start_text: str, stop_text: str, step_text: str) -> tuple[Any, ...]:
    start, stop, step = (_number(t) for t in (start_text, stop_text, step_text))
    if step == 0 or (stop - start) * step < 0:
        raise SweepError(
            f"bad --vary {item!r}: the step {step_text.strip()} does not lead from "
            f"{start_text.strip()} to {stop_text.strip()}"
        )
    # Decimal arithmetic is exact on the numbers as written; the tolerance keeps a stop that is a
    # whole number of steps away (to 1e-9 of a step) inside the range.
    count = int((stop - start) / step + Decimal("1e-9")) + 1
    integers = all(re.fullmatch(r"[+-]?[0-9_]+", t.strip()) for t in (start_text, stop_text, step_text))
    points = (start + i * step for i in range(count))
    return tuple(int(p) if integers else float(p) for p in points)


def _values(raw: str) -> list[Any]:
    try:
        return tomllib.loads(f"v = [{raw}]")["v"]
    except tomllib.TOMLDecodeError:
        pass
    values = []
    for text in raw.split(","):  # bare words are strings, as in `--set`
        text = text.strip()
        try:
            values.append(tomllib.loads(f"v = {text}")["v"])
        except tomllib.TOMLDecodeError:
            values.append(text)
    return values


def toml_value(value: Any) -> str:
    """A value as TOML text, for a `key=value` override (floats round-trip exactly)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return (
            repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else ("inf" if value > 0 else "-inf"))
        )
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise SweepError(f"cannot write {value!r} as a TOML value")


def run_id(overrides: dict[str, Any], seed: int | None, controller: str) -> str:
    """A stable id of one run: the same overrides, seed and controller give the same id anywhere."""
    text = json.dumps({"set": overrides, "seed": seed, "controller": controller}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def grid(
    scenario: str | Path,
    vary: Sequence[str],
    *,
    seeds: int | None = None,
    controllers: Sequence[str] | None = None,
    overrides: Sequence[str] = (),
) -> tuple[list[Axis], list[Run]]:
    """The runs of a sweep, each scenario loaded (and so validated), in a fixed order: controller,
    then the axes in the order given (the last one fastest), then the seed."""
    axes = [parse_vary(item) for item in vary]
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise SweepError(f"--vary names a key twice: {', '.join(sorted(k for k in set(keys) if keys.count(k) > 1))}")
    fixed: dict[str, Any] = {}
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ScenarioError(f"bad --set {item!r}: expected key=value, for example plant.parameters.mass=5.5")
        fixed[key.strip()] = _values(raw.strip())[0] if raw.strip() else raw.strip()
    if seeds is not None:
        if seeds < 1:
            raise SweepError(f"--seeds: expected at least 1, found {seeds}")
        if "noise.seed" in keys or "noise.seed" in fixed:
            raise SweepError("--seeds sets noise.seed; do not also vary or set it")
    base = scenario_mod.load(scenario, list(overrides))
    kinds = list(controllers) if controllers else [base.controller.kind]
    for kind in kinds:
        if kind not in KINDS:
            raise ScenarioError(f"unknown controller kind {kind!r}, expected one of {', '.join(KINDS)}")
    seed_values: list[int | None] = list(range(1, seeds + 1)) if seeds is not None else [None]
    runs, seen = [], set()
    for kind in kinds:
        for point in itertools.product(*(a.values for a in axes)):
            varied = dict(zip(keys, point))
            for seed in seed_values:
                items = [*overrides, *(f"{k}={toml_value(v)}" for k, v in varied.items())]
                if seed is not None:
                    items.append(f"noise.seed={seed}")
                s = scenario_mod.load(scenario, items)
                rid = run_id({**fixed, **varied}, seed, kind)
                if rid in seen:
                    continue  # a list that repeats a value
                seen.add(rid)
                runs.append(Run(rid, varied, s.noise.seed, kind, tuple(items), s))
    return axes, runs


# --------------------------------------------------------------------------------------------------
# One run, on a worker


@dataclass(frozen=True)
class _Task:
    run_id: str
    scenario: Scenario
    controller: str


@dataclass(frozen=True)
class _Outcome:
    run_id: str
    status: str  # "ok" or "failed"
    error: str
    figures: dict[str, Any]  # the flattened summary; empty when the run failed before it started


_sessions: dict[int, Any] = {}  # master.Session by thread id, in each worker process
_sessions_lock = threading.Lock()


def _session():
    from cosim import master

    ident = threading.get_ident()
    with _sessions_lock:
        session = _sessions.get(ident)
        if session is None:
            session = _sessions[ident] = master.Session()
    return session


def _close_sessions() -> None:
    with _sessions_lock:
        sessions = list(_sessions.values())
        _sessions.clear()
    for session in sessions:
        session.close()


def _run_task(task: _Task) -> _Outcome:
    """Run one grid point through this worker's session; every failure is an outcome, not an exception."""
    import controller as ctl
    from cosim import fmu as fmu_mod
    from cosim import master

    try:
        result = _session().run(task.scenario, kind=task.controller, logs=[])
    except master.RunFailed as exc:
        return _Outcome(task.run_id, "failed", str(exc), flatten(exc.summary))
    except (ScenarioError, fmu_mod.FmuFileError, fmu_mod.PlantError, ctl.ControllerError) as exc:
        _discard_session()  # the instance may be left in any state; the next run starts afresh
        return _Outcome(task.run_id, "failed", str(exc), {})
    except Exception as exc:  # noqa: BLE001 - a bug in one run must not cost the sweep its other runs
        _discard_session()
        return _Outcome(task.run_id, "failed", f"{type(exc).__name__}: {exc}", {})
    return _Outcome(task.run_id, "ok", "", flatten(result.summary))


def _discard_session() -> None:
    with _sessions_lock:
        session = _sessions.pop(threading.get_ident(), None)
    if session is not None:
        session.close()


def flatten(summary: RunSummary) -> dict[str, Any]:
    """Every scalar figure of a summary by column name: nested tables joined with `_`, moves as
    move0_..., move1_..."""
    out: dict[str, Any] = {}
    for key, value in summary.to_dict().items():
        if key in _NOT_FIGURES:
            continue
        if key == "moves":
            for i, move in enumerate(value):
                out.update({f"move{i}_{k}": v for k, v in move.items()})
        elif isinstance(value, dict):
            out.update({f"{key}_{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def figure_columns(moves: int) -> list[str]:
    """The figure columns of a summary with `moves` moves, in the order of `flatten`."""
    columns = []
    for f in fields(RunSummary):
        if f.name in _NOT_FIGURES:
            continue
        if f.name == "moves":
            columns += [f"move{i}_{g.name}" for i in range(moves) for g in fields(MoveSummary)]
        elif f.name == "controller_time_s":
            columns += [f"{f.name}_{g.name}" for g in fields(Timing)]
        else:
            columns.append(f.name)
    return columns


# --------------------------------------------------------------------------------------------------
# The executor layer: the only code that knows how runs reach a worker


class _LocalExecutor:
    """Worker processes on this machine, each with its own session (spawned: safe with threads in
    the caller, such as a progress bar's)."""

    def __init__(self, workers: int) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"), initializer=_init_local_worker
        )

    def run(self, tasks: Iterable[_Task]) -> Iterator[_Outcome]:
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        futures = [self._pool.submit(_run_task, task) for task in tasks]
        try:
            for future in as_completed(futures):
                yield future.result()
        except BrokenProcessPool as exc:
            raise SweepFailed(
                f"a worker process died ({exc}); the rows written so far are kept, "
                "start the sweep again with the same output folder to continue"
            ) from None
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def _init_local_worker() -> None:
    from multiprocessing import util

    if hasattr(os, "setpgrp"):
        os.setpgrp()  # Ctrl-C in the terminal reaches the sweep, not the runs (they would record it as a failure)
    util.Finalize(None, _close_sessions, exitpriority=10)  # run when the worker process exits


class _DaskExecutor:
    """Runs on a Dask distributed cluster: a scheduler address, a Client or a (Local)Cluster."""

    def __init__(self, scheduler: Any) -> None:
        from distributed import Client

        self._own = not isinstance(scheduler, Client)
        if isinstance(scheduler, str):
            self._client = Client(scheduler)
        elif self._own:
            self._client = Client(scheduler)  # a cluster object
        else:
            self._client = scheduler
        self._client.register_plugin(_session_plugin())  # again: replaces (and tears down) an earlier one

    def run(self, tasks: Iterable[_Task]) -> Iterator[_Outcome]:
        from distributed import as_completed

        futures = {}
        for task in tasks:
            futures[self._client.submit(_run_task, task, pure=False)] = task
        try:
            for future in as_completed(futures):
                try:
                    yield future.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the run crashed its workers
                    task = futures[future]
                    yield _Outcome(task.run_id, "failed", f"{type(exc).__name__}: {exc}", {})
        finally:
            self._client.cancel(list(futures))

    def close(self) -> None:
        if self._own:
            self._client.close()


def _session_plugin() -> Any:
    from distributed.diagnostics.plugin import WorkerPlugin

    class SessionPlugin(WorkerPlugin):
        """Closes the worker's sessions (and removes their extracted FMUs) when the worker stops."""

        name = "cosim-sweep-session"

        def teardown(self, worker: Any) -> None:
            _close_sessions()

    return SessionPlugin()


def _executor(workers: int | None, scheduler: Any) -> _LocalExecutor | _DaskExecutor:
    if scheduler is not None:
        return _DaskExecutor(scheduler)
    return _LocalExecutor(workers or os.cpu_count() or 1)


# --------------------------------------------------------------------------------------------------
# The table


class _Table:
    """results.csv, one row per run, appended and flushed as each run arrives."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = path
        self.columns = columns
        self.done: dict[str, dict[str, Any]] = {}
        if path.exists() and path.stat().st_size:
            _drop_partial_line(path)
            with path.open(newline="", encoding="utf-8") as f:
                reader = csv.reader(f)
                header = next(reader, None)
                if header != columns:
                    raise SweepError(f"{path} holds another sweep (its columns differ); choose another output folder")
                for values in reader:
                    if len(values) == len(columns):
                        row = _parse_row(dict(zip(columns, values)))
                        self.done[row["run_id"]] = row
        new = not path.exists() or path.stat().st_size == 0
        self._file = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._file, columns, restval="", extrasaction="raise")
        if new:
            self._writer.writeheader()
            self._file.flush()

    def append(self, row: dict[str, Any]) -> None:
        self._writer.writerow({k: "" if v is None else v for k, v in row.items()})
        self._file.flush()
        # kept as it reads back from the file, so that a resumed sweep returns the same rows
        cells = {c: "" if row.get(c) is None else str(row[c]) for c in self.columns}
        self.done[row["run_id"]] = _parse_row(cells)

    def close(self) -> None:
        self._file.close()


def _drop_partial_line(path: Path) -> None:
    """A sweep killed while writing may leave half a row: cut the file back to its last full line."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with path.open("r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def _parse_row(row: dict[str, str]) -> dict[str, Any]:
    return {k: v if k in ("run_id", "controller", "status", "error") else _parse_cell(v) for k, v in row.items()}


def _parse_cell(text: str) -> Any:
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    if text.startswith(("[", "{")):
        try:
            return tomllib.loads(f"v = {text.replace('True', 'true').replace('False', 'false')}")["v"]
        except tomllib.TOMLDecodeError:
            pass
    return text


def _check_manifest(out: Path, scenario: Scenario, name: str) -> None:
    """The output folder belongs to one base scenario: resuming with another would mix two sweeps."""
    path = out / MANIFEST
    digest = hashlib.sha256(scenario.source.encode()).hexdigest()
    if path.exists():
        recorded = json.loads(path.read_text(encoding="utf-8"))
        if recorded.get("scenario_sha256") != digest:
            raise SweepError(
                f"{out} holds a sweep of another scenario ({recorded.get('scenario')!r}, a different "
                f"text); choose another output folder"
            )
        return
    path.write_text(json.dumps({"scenario": name, "scenario_sha256": digest}, indent=2) + "\n", encoding="utf-8")


# --------------------------------------------------------------------------------------------------
# The entry point


@dataclass(frozen=True)
class SweepResult:
    out: Path  # the output folder
    table: Path  # results.csv
    rows: list[dict[str, Any]]  # every run of the grid, in grid order (earlier sweeps' rows included)
    executed: int  # runs done by this call
    skipped: int  # runs found in the table already
    failed: int  # rows with status "failed" (all of them, not only this call's)
    figures: list[Path] = field(default_factory=list)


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
    _build_plants(runs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _check_manifest(out, runs[0].scenario, str(scenario))
    moves = max(len(r.scenario.moves) for r in runs)
    columns = [*_ID_COLUMNS[:1], *(a.key for a in axes), *_ID_COLUMNS[1:], *figure_columns(moves)]
    table = _Table(out / RESULTS, columns)
    by_id = {r.run_id: r for r in runs}
    todo = [r for r in runs if r.run_id not in table.done]
    done = failed = 0
    try:
        if progress is not None:
            progress(0, 0, len(todo))
        if todo:
            executor = _executor(workers, scheduler)
            try:
                for outcome in executor.run(_Task(r.run_id, r.scenario, r.controller) for r in todo):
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
                executor.close()
    finally:
        table.close()
    rows = [table.done[r.run_id] for r in runs]
    return SweepResult(
        out,
        table.path,
        rows,
        done,
        len(runs) - len(todo),
        sum(r["status"] != "ok" for r in rows),
        write_figures(rows, axes, out),
    )


def _build_plants(runs: list[Run]) -> None:
    """Build each built-in FMU once here, so that the workers do not all build it at the same time."""
    from cosim import master

    plants = {
        (r.scenario.plant.fmu, r.scenario.plant.fmi_version): r.scenario for r in runs if r.scenario.builtin_plant
    }
    for scenario in plants.values():
        master.plant_path(scenario)


# --------------------------------------------------------------------------------------------------
# Plots


def time_optimal_limit(rows: Sequence[dict[str, Any]]) -> dict[str, float]:
    """The shortest feasible motion time per controller, from the runs that became time-optimal: the
    motion time they achieved (the controller moved as fast as the current bound allows)."""
    limits: dict[str, list[float]] = {}
    for row in rows:
        if (
            row["status"] == "ok"
            and row.get("move0_time_optimal")
            and row.get("move0_planned_motion_time_s") is not None
        ):
            limits.setdefault(row["controller"], []).append(row["move0_planned_motion_time_s"])
    return {kind: min(values) for kind, values in limits.items()}


def write_figures(rows: Sequence[dict[str, Any]], axes: Sequence[Axis], out: Path) -> list[Path]:
    """Energy against motion time when the motion time is varied, else the distributions of the RMS
    error and the energy per controller. PNG files in `out`; their paths."""
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return []
    from matplotlib.figure import Figure  # no pyplot: no global backend, no display

    from cosim.plots import STYLE

    kinds = list(dict.fromkeys(r["controller"] for r in ok))
    if any(a.key == MOTION_TIME_KEY for a in axes):
        fig = Figure(figsize=(7, 4.5), constrained_layout=True)
        ax = fig.subplots()
        limits = time_optimal_limit(ok)
        for kind in kinds:
            style = STYLE.get(kind, dict(label=kind))
            mine = [r for r in ok if r["controller"] == kind]
            times = sorted({r[MOTION_TIME_KEY] for r in mine})
            medians = [_median([r["energy_A2"] for r in mine if r[MOTION_TIME_KEY] == t]) for t in times]
            ax.plot(times, medians, marker="o", markersize=4, **style)
            fast = [r for r in mine if r.get("move0_time_optimal")]
            if fast:
                ax.plot(
                    [r[MOTION_TIME_KEY] for r in fast],
                    [r["energy_A2"] for r in fast],
                    "x",
                    color="k",
                    markersize=7,
                    label="became time-optimal" if kind == next(iter(limits)) else None,
                )
        for i, limit in enumerate(sorted(set(limits.values()))):
            ax.axvline(limit, color="k", linestyle=":", linewidth=1)
            names = ", ".join(STYLE.get(k, {}).get("label", k) for k, v in limits.items() if v == limit)
            ax.annotate(
                f"shortest feasible {limit:.3g} s ({names})",
                (limit, 1),
                xycoords=("data", "axes fraction"),
                xytext=(3, -12 - 11 * i),
                textcoords="offset points",
                fontsize=8,
            )
        ax.set_xlabel("requested motion time [s]")
        ax.set_ylabel("energy sum u^2 [A^2]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        path = out / "energy-vs-motion-time.png"
    else:
        fig = Figure(figsize=(9, 4), constrained_layout=True)
        panels = fig.subplots(1, 2)
        for ax, column, label in (
            (panels[0], "rms_error_m", "RMS error [m]"),
            (panels[1], "energy_A2", "energy [A^2]"),
        ):
            data = [[r[column] for r in ok if r["controller"] == kind and r[column] is not None] for kind in kinds]
            ax.boxplot(data, tick_labels=[STYLE.get(k, {}).get("label", k) for k in kinds])
            ax.set_ylabel(label)
            ax.tick_params(axis="x", labelsize=8)
            ax.grid(True, axis="y", alpha=0.3)
        panels[0].set_yscale("log")
        path = out / "robustness.png"
    fig.savefig(path, dpi=120)
    return [path]


def _median(values: list[float]) -> float:
    values = sorted(values)
    mid = len(values) // 2
    return values[mid] if len(values) % 2 else 0.5 * (values[mid - 1] + values[mid])
