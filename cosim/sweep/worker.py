"""One run of a sweep, on a worker: every worker thread keeps one `master.Session` (the FMU extracted
and loaded once, reset between runs), closed when the worker stops, which removes the extracted FMU.
"""

from __future__ import annotations

import contextlib
import os
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from cosim.scenario import Scenario, ScenarioError
from cosim.sweep.table import flatten

if TYPE_CHECKING:
    from cosim.master import Session


@dataclass(frozen=True)
class Task:
    run_id: str
    scenario: Scenario
    controller: str


@dataclass(frozen=True)
class Outcome:
    run_id: str
    status: str  # "ok", "failed", or INTERRUPTED (a stop signal: not a row, the sweep stops)
    error: str
    figures: dict[str, Any]  # the flattened summary; empty when the run failed before it started


INTERRUPTED = "interrupted"

_sessions: dict[int, Session] = {}  # by thread id, in each worker process
_sessions_lock = threading.Lock()


def _session() -> Session:
    from cosim import master

    ident = threading.get_ident()
    with _sessions_lock:
        session = _sessions.get(ident)
        if session is None:
            session = _sessions[ident] = master.Session()
    return session


def close_sessions() -> None:
    """Close every session of this process (when the worker stops)."""
    with _sessions_lock:
        sessions = list(_sessions.values())
        _sessions.clear()
    for session in sessions:
        session.close()


def _discard_session() -> None:
    with _sessions_lock:
        session = _sessions.pop(threading.get_ident(), None)
    if session is not None:
        session.close()


def run_task(task: Task) -> Outcome:
    """Run one grid point through this worker's session; every failure is an outcome, not an exception."""
    import controller as ctl
    from cosim import fmu as fmu_mod
    from cosim import master

    try:
        result = _session().run(task.scenario, kind=task.controller, logs=[])
    except master.RunFailed as exc:
        if exc.exit_code > 128:  # stopped by a signal: the run is not done
            return Outcome(task.run_id, INTERRUPTED, str(exc), {"signal": exc.exit_code - 128})
        return Outcome(task.run_id, "failed", str(exc), flatten(exc.summary))
    except (ScenarioError, fmu_mod.FmuFileError, fmu_mod.PlantError, ctl.ControllerError) as exc:
        _discard_session()  # the instance may be left in any state; the next run starts afresh
        return Outcome(task.run_id, "failed", str(exc), {})
    except Exception as exc:  # noqa: BLE001 - a bug in one run must not cost the sweep its other runs
        _discard_session()
        return Outcome(task.run_id, "failed", f"{type(exc).__name__}: {exc}", {})
    return Outcome(task.run_id, "ok", "", flatten(result.summary))


def serve(conn: Any, tmp: str | None = None) -> None:
    """A local worker process: runs the tasks that arrive on `conn` until None, a stop signal or the
    end of the pipe; its sessions are closed on the way out (which removes the extracted FMUs).
    `tmp`: the folder for its temporary files (the FMUs it extracts), instead of TMPDIR."""
    import tempfile

    from cosim import interrupts

    tempfile.tempdir = tmp
    if hasattr(os, "setpgrp"):
        os.setpgrp()  # Ctrl-C in the terminal reaches the sweep, which stops the workers
    interrupts.install()
    task: Task | None = None
    try:
        while (task := conn.recv()) is not None:
            conn.send(run_task(task))
            task = None
    except KeyboardInterrupt as exc:  # a stop signal between runs, or while one was starting
        with contextlib.suppress(OSError, ValueError):
            signum = interrupts.signum_of(exc)
            conn.send(Outcome(task.run_id if task else "", INTERRUPTED, str(exc), {"signal": signum}))
    except EOFError:  # the sweep is gone
        pass
    finally:
        close_sessions()
