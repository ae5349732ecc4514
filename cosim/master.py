"""The co-simulation master: one run of a scenario, the FMU stepped against the controller.

Everything that can be prepared is prepared before the loop (FMU built and opened, names resolved,
controller and its QPs set up, noise drawn, arrays allocated); the loop itself reads: measure, control,
record, step. The master opens the recorders the scenario (or `logs`) asks for through
`cosim.recorders`; it imports no logging library itself.
"""

from __future__ import annotations

import math
import pickle
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

import controller as ctl
from cosim import fmu as fmu_mod
from cosim.errors import FailureError
from cosim.pacing import Pacer
from cosim.recorders import Recorder, RecorderError, open_recorders
from cosim.scenario import Scenario
from cosim.signals import RunInfo, Signals
from cosim.summary import RunSummary, SummaryInputs, summarize

Progress = Callable[[int, int], None]

# Arrays the loop fills, one value per sample; the summary and the comparison plots read them.
_ARRAYS = (
    "t",
    "position_ref",
    "position_measured",
    "position_true",
    "current",
    "disturbance_acting",
    "disturbance_estimate",
    "horizon",
    "k_star",
    "qps",
    "controller_time_s",
)


class RunFailed(FailureError):
    """A run that stopped before its end; `summary` covers the samples done, logs are finalised."""

    def __init__(self, message: str, summary: RunSummary) -> None:
        super().__init__(message)
        self.summary = summary


@dataclass(frozen=True)
class RunResult:
    summary: RunSummary
    arrays: dict[str, np.ndarray]  # per-sample values of _ARRAYS, for plots


def plant_path(scenario: Scenario, fmu: Path | None = None) -> Path:
    """The FMU of a scenario: an explicit path, a user FMU, or a built-in one built when needed."""
    if fmu is not None:
        return Path(fmu)
    builtin = scenario.builtin_plant
    if builtin is None:
        return scenario.fmu_path()
    import models  # imported here: building is only needed for built-in plants

    return models.ensure_fmu(builtin, scenario.plant.fmi_version)


def build_controller(scenario: Scenario, kind: str | None = None) -> ctl.Controller:
    """The scenario's controller of `kind` (default: the scenario's), its by_kind settings applied."""
    spec = scenario.controller_for(kind)
    return ctl.make_controller(spec.kind, spec.model.lti(), spec.settings)


def log_stem(scenario: Scenario, kind: str, out: Path | None = None) -> Path:
    """`out` (a file stem or a folder), or logs/<scenario>-<controller>-<timestamp>."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S-%f")[:-3]
    name = f"{scenario.name}-{kind}-{stamp}"
    if out is None:
        return Path(scenario.logs.dir) / name
    out = Path(out)
    if out.is_dir() or str(out).endswith(("/", "\\")):
        return out / name
    return out.with_suffix("") if out.suffix in (".rrd", ".mcap", ".json") else out


def run(
    scenario: Scenario,
    *,
    kind: str | None = None,
    fmu: Path | None = None,
    logs: Iterable[str] | None = None,
    out: Path | None = None,
    progress: Progress | None = None,
    session: Session | None = None,
    realtime: float | None = None,
) -> RunResult:
    """Run one co-simulation. `logs`: which of "rrd", "mcap" (and "live") to write (None: as the scenario
    says). With a `session`, the FMU instance and the prepared controller are reused from earlier runs.
    `realtime`: pace the loop at that factor of real time (`cosim.pacing`; None: as fast as it goes)."""
    kind = kind or scenario.controller.kind
    controller = session.controller(scenario, kind) if session else build_controller(scenario, kind)
    path = plant_path(scenario, fmu)
    v = scenario.plant.variables
    mapping = fmu_mod.Mapping(v.input, v.position, v.velocity or None, v.disturbance or None)
    plant_context: AbstractContextManager[fmu_mod.Plant]
    if session is not None:
        plant_context = nullcontext(session.plant(path, mapping, scenario.plant.parameters))
    else:
        plant_context = fmu_mod.Plant(path, mapping, scenario.plant.parameters)
    prepared = _prepare(scenario, kind, controller, path, logs, out)
    pacer = Pacer(controller.dt, realtime) if realtime else None
    with plant_context as plant:
        summary, closing_error = _execute(prepared, plant, progress, pacer)
    if summary.status != "ok":
        raise RunFailed(summary.error or "the run failed", summary)
    if closing_error is not None:
        raise RunFailed(f"the logs could not be finalised: {closing_error}", summary)
    return RunResult(summary, prepared.arrays)


@dataclass(frozen=True)
class _Prepared:
    """One run, prepared before its first sample: what the loop, the recorders and the summary need."""

    controller: ctl.Controller
    moves: tuple[ctl.Move, ...]
    noise: np.ndarray  # one measurement-noise value per sample; its size is the number of samples
    arrays: dict[str, np.ndarray]  # _ARRAYS, filled by the loop
    current_bounds: tuple[Any, Any]  # u_min, u_max, for the recorders
    log_kinds: list[str]  # which of "rrd", "mcap" to write
    stem: Path | None  # the log files' stem; None: no logs
    info: RunInfo
    summary: SummaryInputs


def _prepare(
    scenario: Scenario, kind: str, controller: ctl.Controller, path: Path, logs: Iterable[str] | None, out: Path | None
) -> _Prepared:
    dt = controller.dt
    steps = int(round(scenario.duration / dt))
    settings = scenario.controller_for(kind).settings
    kinds = [k for k in ("rrd", "mcap") if getattr(scenario.logs, k)] if logs is None else list(logs)
    stem = log_stem(scenario, kind, out) if kinds else None
    log_paths = {k: log_file(stem, k) if stem is not None and k in kinds else None for k in ("rrd", "mcap")}
    log_paths["summary"] = log_file(stem, "json") if stem is not None else None
    moves = tuple(ctl.Move(m.time, m.target, m.motion_time) for m in scenario.moves)
    return _Prepared(
        controller=controller,
        moves=moves,
        noise=np.random.default_rng(scenario.noise.seed).normal(0.0, scenario.noise.std, steps),
        arrays={name: np.full(steps, np.nan) for name in _ARRAYS},
        current_bounds=(settings.u_min, settings.u_max),
        log_kinds=kinds,
        stem=stem,
        info=RunInfo(scenario.name, kind, dt, str(path), controller.n_max, scenario.source),
        summary=SummaryInputs(
            scenario=scenario.name,
            controller=kind,
            fmu=str(path),
            dt=dt,
            n_min=settings.n_min,
            moves=moves,
            settle_band=scenario.summary.settle_band,
            rms_window=scenario.summary.rms_window,
            logs=log_paths,
        ),
    )


def _execute(
    run: _Prepared, plant: fmu_mod.Plant, progress: Progress | None, pacer: Pacer | None = None
) -> tuple[RunSummary, str | None]:
    """The loop, then the summary and the closed logs, whatever stopped the loop. Returns the summary
    and the first error in finalising the logs."""
    recorders = open_recorders(run.log_kinds, run.stem, run.info) if run.stem is not None else []
    error = None
    start = time.perf_counter()
    try:
        with _StopRequest().installed() as stop:
            _loop(run, plant, recorders, progress, stop, pacer)
    except KeyboardInterrupt:
        error = f"interrupted at t = {_samples_done(run.arrays) * run.controller.dt:g} s"
    except (fmu_mod.PlantError, ctl.ControllerError, RecorderError) as exc:
        error = f"{exc}"
    except BaseException as exc:  # a bug: finalise the logs with what happened, then let it surface
        error = f"{type(exc).__name__}: {exc}"
        raise
    finally:
        wall = time.perf_counter() - start
        steps = run.noise.size if error is None else _samples_done(run.arrays)
        misses = None if pacer is None else pacer.misses
        summary = summarize(run.summary, run.arrays, steps=steps, wall_time_s=wall, error=error, deadline_misses=misses)
        closing_error = _finalise(recorders, summary)
    return summary, closing_error


class Session:
    """Plants and controllers kept between the runs of one process, for sweeps: each FMU is extracted
    and loaded once and reset for every run (no library reloads), each controller prepared once per
    settings and reset by the run. Runs in one session are sequential. Use as a context manager."""

    def __init__(self) -> None:
        self._plants: dict[tuple[str, fmu_mod.Mapping], fmu_mod.Plant] = {}
        self._controllers: dict[bytes, ctl.Controller] = {}

    def plant(self, path: Path, mapping: fmu_mod.Mapping, parameters: dict[str, Any]) -> fmu_mod.Plant:
        key = (str(Path(path).resolve()), mapping)
        plant = self._plants.get(key)
        if plant is None:
            plant = self._plants[key] = fmu_mod.Plant(path, mapping, parameters)
        else:
            plant.reset(parameters)
        return plant

    def controller(self, scenario: Scenario, kind: str) -> ctl.Controller:
        # The controller's kind, model and settings are plain data (numpy arrays, where the Python API
        # put them, included): their pickle identifies them, where a repr would round arrays.
        key = pickle.dumps(scenario.controller_for(kind))
        controller = self._controllers.get(key)
        if controller is None:
            controller = self._controllers[key] = build_controller(scenario, kind)
        return controller

    def run(self, scenario: Scenario, **options: Any) -> RunResult:
        return run(scenario, session=self, **options)

    def close(self) -> None:
        plants, self._plants = self._plants, {}
        for plant in plants.values():
            plant.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def log_file(stem: Path, kind: str) -> str:
    """The log file of one kind next to `stem` (appending, not replacing: names may contain dots)."""
    return f"{stem}.{kind}"


class _StopRequest:
    """Ctrl-C becomes a request that the loop honours between samples, so that no recorder is cut off
    in the middle of writing a batch; a second Ctrl-C interrupts at once."""

    def __init__(self) -> None:
        self.requested = False

    @contextmanager
    def installed(self) -> Iterator[_StopRequest]:
        if threading.current_thread() is not threading.main_thread():
            yield self  # signals reach the main thread only; nothing to install
            return
        previous = signal.getsignal(signal.SIGINT)

        def handler(signum: int, frame: object) -> None:
            self.requested = True
            signal.signal(signal.SIGINT, previous)

        signal.signal(signal.SIGINT, handler)
        try:
            yield self
        finally:
            signal.signal(signal.SIGINT, previous)


def _samples_done(arrays: dict[str, np.ndarray]) -> int:
    """Samples the loop completed: a filled `current` marks one (it is written last)."""
    return int(np.count_nonzero(~np.isnan(arrays["current"])))


def _finalise(recorders: Sequence[Recorder], summary: RunSummary) -> str | None:
    """Write the summary JSON and close every recorder, each on its own: one that fails must not cost
    the others their logs. Returns the first error, if any."""
    first = None
    path = summary.logs.get("summary")
    if path is not None:
        try:
            summary.write_json(Path(path))
        except OSError as exc:
            first = f"{path}: {exc}"
    for recorder in recorders:
        try:
            recorder.close(summary=summary.to_dict(), error=summary.error)
        except Exception as exc:  # noqa: BLE001 - any recorder failure; the others must still close
            first = first or f"{type(recorder).__name__}: {exc}"
    return first


def _loop(
    run: _Prepared,
    plant: fmu_mod.Plant,
    recorders: Sequence[Recorder],
    progress: Progress | None,
    stop: _StopRequest,
    pacer: Pacer | None = None,
) -> None:
    controller, moves, noise, a = run.controller, run.moves, run.noise, run.arrays
    dt, steps = controller.dt, noise.size
    u_min, u_max = run.current_bounds
    first = plant.read()
    y0 = first.position + noise[0]
    controller.reset(y0)
    every = max(1, steps // 100)
    clock = time.perf_counter
    for k in range(steps) if pacer is None else pacer.paced(steps):
        if stop.requested:
            raise KeyboardInterrupt
        t = k * dt
        out = first if k == 0 else plant.read()
        y = out.position + noise[k]
        ref = ctl.reference_at(moves, t, dt, y0)
        tic = clock()
        step = controller.step(y, ref)
        elapsed = clock() - tic
        u = float(step.u[0])
        plant.set_input(u)

        d_hat = float(step.d_hat[0]) if step.d_hat.size else math.nan
        y_ref = float(ref.y_ref[0])
        a["t"][k], a["position_ref"][k], a["position_measured"][k], a["position_true"][k] = t, y_ref, y, out.position
        a["disturbance_acting"][k], a["disturbance_estimate"][k] = out.disturbance, d_hat
        a["horizon"][k], a["k_star"][k], a["qps"][k], a["controller_time_s"][k] = step.n, step.k_star, step.qps, elapsed
        a["current"][k] = u  # last: a filled `current` marks the sample as done
        if recorders:
            signals = Signals(
                t=t,
                position_ref=y_ref,
                position_measured=y,
                position_true=out.position,
                velocity=out.velocity,
                current=u,
                current_min=u_min,
                current_max=u_max,
                disturbance_acting=out.disturbance,
                disturbance_estimate=d_hat,
                current_target=float(step.u_ref[0]),
                horizon=step.n,
                k_star=step.k_star,
                motion_time_remaining=step.k_star * dt,
                solve_time_s=elapsed,
                qps=step.qps,
                iterations=step.iterations,
                status=step.status,
                plan_position=step.y_plan[:, 0],
                plan_current=step.u_plan[:, 0],
            )
            for recorder in recorders:
                recorder.sample(t, signals)
        plant.step(dt)
        if progress is not None and (k % every == 0 or k == steps - 1):
            progress(k + 1, steps)
