"""One run of a sweep, on a worker: every worker thread keeps one `master.Session` (the FMU extracted
and loaded once, reset between runs), closed when the worker stops, which removes the extracted FMU.
"""

from __future__ import annotations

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
    status: str  # "ok" or "failed"
    error: str
    figures: dict[str, Any]  # the flattened summary; empty when the run failed before it started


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
        return Outcome(task.run_id, "failed", str(exc), flatten(exc.summary))
    except (ScenarioError, fmu_mod.FmuFileError, fmu_mod.PlantError, ctl.ControllerError) as exc:
        _discard_session()  # the instance may be left in any state; the next run starts afresh
        return Outcome(task.run_id, "failed", str(exc), {})
    except Exception as exc:  # noqa: BLE001 - a bug in one run must not cost the sweep its other runs
        _discard_session()
        return Outcome(task.run_id, "failed", f"{type(exc).__name__}: {exc}", {})
    return Outcome(task.run_id, "ok", "", flatten(result.summary))
