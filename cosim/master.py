"""The co-simulation master: one run of a scenario, the FMU stepped against the controller.

Everything that can be prepared is prepared before the loop (FMU built and opened, names resolved,
controller and its QPs set up, noise drawn, arrays allocated); the loop itself reads: measure, control,
record, step. The master opens the recorders the scenario (or `logs`) asks for through
`cosim.recorders`; it imports no logging library itself.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

import controller as ctl
from controller.eompc import moving_floor
from cosim import cloop, controller_fmu_loop, interrupts, preroll
from cosim import controller_fmu as ctrl_fmu
from cosim import fmu as fmu_mod
from cosim.actuation import ActuationDelay
from cosim.errors import FailureError
from cosim.interrupts import StopRequest as _StopRequest
from cosim.pacing import LoopClock, Pacer
from cosim.recorders import Recorder, RecorderError, open_recorders
from cosim.scenario import Scenario, ScenarioError
from cosim.session import Session as Session  # master.Session, as before
from cosim.signals import RUN_ARRAYS, RunInfo, Signals
from cosim.summary import RunSummary, SummaryInputs, summarize

Progress = Callable[[int, int], None]

# Arrays the loop fills, one value per sample; the summary and the comparison plots read them.
_ARRAYS = RUN_ARRAYS


class RunFailed(FailureError):
    """A run that stopped before its end; `summary` covers the samples done, logs are finalised."""

    def __init__(self, message: str, summary: RunSummary, exit_code: int | None = None) -> None:
        super().__init__(message)
        self.summary = summary
        if exit_code is not None:  # stopped by a signal: 128 + its number
            self.exit_code = exit_code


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

    if builtin not in models.PLANTS:
        choices = " or ".join(f"builtin:{name}" for name in models.PLANTS)
        raise fmu_mod.FmuFileError(f"plant.fmu = {scenario.plant.fmu!r}: no such built-in plant, expected {choices}")
    return models.ensure_fmu(builtin, scenario.plant.fmi_version)


def build_controller(scenario: Scenario, kind: str | None = None) -> ctl.Controller:
    """The scenario's controller of `kind` (default: the scenario's), its by_kind settings applied."""
    spec = scenario.controller_for(kind)
    if spec.kind in scenario.kind_errors:
        raise ScenarioError(scenario.kind_errors[spec.kind])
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
    isolated: bool = False,
    realtime: float | None = None,
    controller_fmu: Path | None = None,
    actuation_delay: int = 0,
) -> RunResult:
    """Run one co-simulation. `logs`: which of "rrd", "mcap" (and "live") to write (None: as the
    scenario says). With a `session`, the FMU instance and the prepared controller are reused from
    earlier runs. `isolated`: the FMU in a supervised child process (`cosim.supervise`; not with a
    session), so that an FMU crashing it is a RunFailed naming the FMU and the time, its logs
    repaired. `realtime`: pace the loop at that factor of real time (`cosim.pacing`; None: as fast as
    it goes). `controller_fmu`: step this controller FMU (`cosim export`) instead of the Python
    controller (not with a session). `actuation_delay`: the plant gets the current computed that many
    samples earlier (`cosim.actuation`; 1 is the loop of a parallel (Jacobi) master such as libcosim)."""
    if controller_fmu is not None and session is not None:
        raise ValueError("run: a controller FMU cannot run in a session")
    if isolated and session is None:
        from cosim import supervise

        if supervise.AVAILABLE:
            shared = supervise.SharedArrays()
            prepared = prepare(
                scenario,
                kind=kind,
                fmu=fmu,
                logs=logs,
                out=out,
                allocate=shared.allocate,
                realtime=realtime,
                controller_fmu=controller_fmu,
                actuation_delay=actuation_delay,
            )
            return result(prepared, supervise.execute(prepared, progress))
    prepared = prepare(
        scenario,
        kind=kind,
        fmu=fmu,
        logs=logs,
        out=out,
        session=session,
        realtime=realtime,
        controller_fmu=controller_fmu,
        actuation_delay=actuation_delay,
    )
    return result(prepared, execute(prepared, progress, session))


@dataclass(frozen=True)
class Outcome:
    """How the loop of one run ended: its summary, the first error in finalising the logs, and the
    stop signal that ended it (None: it was not stopped by a signal)."""

    summary: RunSummary
    closing_error: str | None = None
    signum: int | None = None


def result(run: Prepared, outcome: Outcome) -> RunResult:
    """The result of a run that ended well, else RunFailed (exit code 128 + signal when stopped by one)."""
    summary = outcome.summary
    code = None if outcome.signum is None else interrupts.exit_code(outcome.signum)
    if summary.status != "ok":
        also = f" (and {outcome.closing_error})" if outcome.closing_error else ""
        raise RunFailed(f"{summary.error or 'the run failed'}{also}", summary, exit_code=code)
    if outcome.closing_error is not None:
        raise RunFailed(f"the logs could not be finalised: {outcome.closing_error}", summary)
    return RunResult(summary, run.arrays)


@dataclass(frozen=True)
class Prepared:
    """One run, prepared before its first sample: what the loop, the recorders and the summary need."""

    controller: ctl.Controller | ctrl_fmu.ControllerInfo  # the Python controller, or the controller FMU to open
    moves: tuple[ctl.Move, ...]
    noise: np.ndarray  # one measurement-noise value per sample; its size is the number of samples
    arrays: dict[str, np.ndarray]  # _ARRAYS, filled by the loop
    current_bounds: tuple[Any, Any]  # u_min, u_max, for the recorders
    log_kinds: list[str]  # which of "rrd", "mcap" to write
    stem: Path | None  # the log files' stem; None: no logs
    info: RunInfo
    summary: SummaryInputs
    plant: tuple[Path, fmu_mod.Mapping, dict[str, Any]]  # the FMU, its variables, its parameters
    realtime: float | None = None  # pace the loop at this factor of real time; None: as fast as it goes
    actuation_delay: int = 0  # samples between a computed current and the plant's (cosim.actuation)
    hold: preroll.HoldPlan | None = None  # the servo hold before t = 0 (`cosim.preroll`); None: none

    @property
    def start_time(self) -> float:
        """The plant FMU's start time: before t = 0 by the hold."""
        return 0.0 if self.hold is None else -self.hold.noise.size * self.controller.dt


_Prepared = Prepared  # the loop's name for it

Allocate = Callable[[int], dict[str, np.ndarray]]


def nan_arrays(steps: int) -> dict[str, np.ndarray]:
    """_ARRAYS, NaN-filled, for a run of `steps` samples."""
    return {name: np.full(steps, np.nan) for name in _ARRAYS}


def prepare(
    scenario: Scenario,
    *,
    kind: str | None = None,
    allocate: Allocate = nan_arrays,
    fmu: Path | None = None,
    logs: Iterable[str] | None = None,
    session: Session | None = None,
    out: Path | None = None,
    realtime: float | None = None,
    controller_fmu: Path | None = None,
    actuation_delay: int = 0,
) -> Prepared:
    """Everything before the FMU is opened: the controller, the FMU path, the logs' names, the arrays
    (from `allocate(steps)`); an error here leaves nothing behind."""
    controller, kind = _controller_of(scenario, kind, session, controller_fmu)
    path = plant_path(scenario, fmu)
    v = scenario.plant.variables
    mapping = fmu_mod.Mapping(v.input, v.position, v.velocity or None, v.disturbance or None)
    dt = controller.dt
    steps = int(round(scenario.duration / dt))
    held = int(round(scenario.settle_before / dt))
    settings = scenario.controller_for(kind).settings
    kinds = [k for k in ("rrd", "mcap") if getattr(scenario.logs, k)] if logs is None else list(logs)
    stem = log_stem(scenario, kind, out) if kinds else None
    log_paths = {k: log_file(stem, k) if stem is not None and k in kinds else None for k in ("rrd", "mcap")}
    log_paths["summary"] = log_file(stem, "json") if stem is not None else None
    moves = tuple(ctl.Move(m.time, m.target, m.motion_time) for m in scenario.moves)
    return Prepared(
        controller=controller,
        moves=moves,
        noise=np.random.default_rng(scenario.noise.seed).normal(0.0, scenario.noise.std, steps),
        arrays=allocate(steps),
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
            n_min_moving=_moving_floor(scenario, kind),
            moves=moves,
            settle_band=scenario.summary.settle_band,
            rms_window=scenario.summary.rms_window,
            logs=log_paths,
            controller_fmu=None if controller_fmu is None else str(controller_fmu),
            actuation_delay=actuation_delay,
            settle_before=held * dt,
        ),
        plant=(path, mapping, dict(scenario.plant.parameters)),
        realtime=realtime,
        actuation_delay=actuation_delay,
        hold=preroll.plan(scenario.controller_for(kind), scenario.noise.seed, scenario.noise.std, steps, held)
        if held
        else None,
    )


def _moving_floor(scenario: Scenario, kind: str) -> int | None:
    """The EOMPC kinds' shortest horizon while a move is active (the planner's rule on the scenario's
    model and settings: the Python controller and a controller FMU exported from it alike)."""
    spec = scenario.controller_for(kind)
    s, model = spec.settings, spec.model.lti()
    return moving_floor(s.n_min, s.n_min_moving, model.n + s.input_delay * model.m, model.m)


def _controller_of(
    scenario: Scenario, kind: str | None, session: Session | None, controller_fmu: Path | None
) -> tuple[ctl.Controller | ctrl_fmu.ControllerInfo, str]:
    """The run's controller and its kind: the controller FMU's (checked against the scenario), or
    the Python controller of `kind` (default: the scenario's), the session's when there is one."""
    if controller_fmu is not None:
        info = ctrl_fmu.prepare(scenario, kind, controller_fmu)
        return info, info.kind
    kind = kind or scenario.controller.kind
    return (session.controller(scenario, kind) if session else build_controller(scenario, kind)), kind


def execute(run: Prepared, progress: Progress | None = None, session: Session | None = None) -> Outcome:
    """Open the FMU (or reuse the session's), run the loop, finalise the logs: the outcome."""
    path, mapping, parameters = run.plant
    plant_context: AbstractContextManager[fmu_mod.Plant]
    if session is not None:
        plant_context = nullcontext(session.plant(path, mapping, parameters, start_time=run.start_time))
    else:
        plant_context = fmu_mod.Plant(path, mapping, parameters, start_time=run.start_time)
    with plant_context as plant:
        if isinstance(run.controller, ctrl_fmu.ControllerInfo):
            with ctrl_fmu.ControllerFmu(run.controller) as controller:
                if cloop.wanted(run):
                    cloop.library()  # the C loop compiled or loaded before the loop's clock starts
                return _execute(run, plant, progress, controller)
        return _execute(run, plant, progress)


def _execute(
    run: Prepared, plant: fmu_mod.Plant, progress: Progress | None, controller: ctrl_fmu.ControllerFmu | None = None
) -> Outcome:
    """The loop, then the summary and the closed logs, whatever stopped the loop."""
    try:
        recorders = open_recorders(run.log_kinds, run.stem, run.info) if run.stem is not None else []
    except OSError as exc:  # an unwritable folder, a full disk: before the first sample
        raise RecorderError(f"cannot write the logs {run.stem}.*: {exc}") from None
    error = None
    stop = _StopRequest()
    pacer = Pacer(run.controller.dt, run.realtime) if run.realtime else None
    clock = LoopClock()
    hold = None
    try:
        with interrupts.handled(stop.handler):
            hold = _run_loop(run, plant, controller, recorders, progress, stop, pacer, clock)
    except KeyboardInterrupt as exc:
        stop.finalising = True
        stop.signum = stop.signum or interrupts.signum_of(exc)
        error = f"interrupted by {interrupts.signal_name(stop.signum)} at t = {_time_done(run):g} s"
    except (fmu_mod.PlantError, ctl.ControllerError, RecorderError, ctrl_fmu.ControllerFmuError) as exc:
        error = f"{exc}"
    except OSError as exc:  # a full disk, a removed folder: the logs cannot be written
        error = f"writing the logs failed at t = {_time_done(run):g} s: {exc}"
    except BaseException as exc:  # a bug: finalise the logs with what happened, then let it surface
        error = f"{type(exc).__name__}: {exc}"
        raise
    finally:
        stop.finalising = True  # from here on stop signals are noted only: the end of the logs is written whole
        with interrupts.handled(stop.handler):
            wall = clock.elapsed()
            steps = run.noise.size if error is None else _samples_done(run.arrays)
            misses = None if pacer is None else pacer.misses
            summary = summarize(
                run.summary, run.arrays, steps=steps, wall_time_s=wall, error=error, deadline_misses=misses, hold=hold
            )
            closing_error = _finalise(recorders, summary)
    if error is None and stop.signum is not None:
        raise interrupts.Interrupted(stop.signum)  # it arrived while the complete run was finalised
    return Outcome(summary, closing_error, stop.signum if error is not None else None)


def _time_done(run: Prepared) -> float:
    return _samples_done(run.arrays) * run.controller.dt


def log_file(stem: Path, kind: str) -> str:
    """The log file of one kind next to `stem` (appending, not replacing: names may contain dots)."""
    return f"{stem}.{kind}"


def write_atomically(path: Path, text: str) -> None:
    """`text` to `path` through a temporary file renamed over it: `path` is whole or absent, never cut."""
    partial = path.with_name(f".{path.name}.partial")
    try:
        partial.write_text(text, encoding="utf-8")
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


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
            write_atomically(Path(path), summary.to_json() + "\n")
        except OSError as exc:
            first = f"the summary {path} could not be written: {exc}"
    for recorder in recorders:
        try:
            recorder.close(summary=summary.to_dict(), error=summary.error)
        except Exception as exc:  # noqa: BLE001 - any recorder failure; the others must still close
            first = first or f"{type(recorder).__name__}: {exc}"
    return first


def _run_loop(
    run: _Prepared,
    plant: fmu_mod.Plant,
    controller_fmu: ctrl_fmu.ControllerFmu | None,
    recorders: Sequence[Recorder],
    progress: Progress | None,
    stop: _StopRequest,
    pacer: Pacer | None,
    clock: LoopClock,
) -> preroll.Hold | None:
    """The loop of the run's controller: the controller FMU's (`controller_fmu_loop.loop`) or the Python
    one's; what the hold before t = 0 left (None: no hold). The loop starts `clock` at sample 0."""
    if controller_fmu is not None:
        return controller_fmu_loop.loop(run, plant, controller_fmu, recorders, progress, stop, pacer, clock)
    if isinstance(run.controller, ctl.Controller):
        return _loop(run, run.controller, plant, recorders, progress, stop, pacer, clock)
    raise TypeError(f"the controller FMU {run.controller.path.name} was not opened")


def _loop(
    run: _Prepared,
    controller: ctl.Controller,
    plant: fmu_mod.Plant,
    recorders: Sequence[Recorder],
    progress: Progress | None,
    stop: _StopRequest,
    pacer: Pacer | None,
    clock: LoopClock,
) -> preroll.Hold | None:
    moves, noise, a = run.moves, run.noise, run.arrays
    dt, steps = controller.dt, noise.size
    u_min, u_max = run.current_bounds
    delayed = ActuationDelay(run.actuation_delay)
    hold = None
    if run.hold is not None:  # servoing at the start position before t = 0: the state carries over
        hold = preroll.hold_controller(run.hold, controller, plant, delayed, stop)
        first = plant.read()
        y0 = hold.start_position
    else:
        first = plant.read()
        y0 = first.position + noise[0]
        controller.reset(y0)
    every = max(1, steps // 100)
    clock.start()
    timer = time.perf_counter
    for k in range(steps) if pacer is None else pacer.paced(steps):
        if stop.requested:
            raise KeyboardInterrupt
        t = k * dt
        out = first if k == 0 else plant.read()
        y = out.position + noise[k]
        ref = ctl.reference_at(moves, t, dt, y0)
        tic = timer()
        step = controller.step(y, ref)
        elapsed = timer() - tic
        computed = float(step.u[0])
        u = delayed(computed)
        plant.set_input(u)

        d_hat = float(step.d_hat[0]) if step.d_hat.size else math.nan
        y_ref = float(ref.y_ref[0])
        a["t"][k], a["position_ref"][k], a["position_measured"][k], a["position_true"][k] = t, y_ref, y, out.position
        a["disturbance_acting"][k], a["disturbance_estimate"][k] = out.disturbance, d_hat
        a["horizon"][k], a["k_star"][k], a["qps"][k], a["controller_time_s"][k] = step.n, step.k_star, step.qps, elapsed
        a["current_computed"][k] = computed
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
    return hold
