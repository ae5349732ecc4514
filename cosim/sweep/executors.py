"""How runs reach a worker, the only code that knows: local worker processes or a Dask cluster. Both
send the same `worker.run_task`; an executor yields the outcomes as they arrive, in any order.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Any, Protocol

from cosim import interrupts
from cosim.sweep.worker import INTERRUPTED, Outcome, Task, close_sessions, run_task, serve


class Executor(Protocol):
    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]: ...

    def close(self) -> None: ...


def executor(workers: int | None, scheduler: Any) -> Executor:
    """Dask when a `scheduler` (address, Client or cluster) is given, else `workers` local processes
    (default: one per core)."""
    if scheduler is not None:
        return DaskExecutor(scheduler)
    return LocalExecutor(workers or os.cpu_count() or 1)


class LocalExecutor:
    """Worker processes on this machine (spawned: safe with threads in the caller, such as a progress
    bar's), each with its own session, started as runs need them.

    A worker that dies costs only the run it was on: killed by a stop signal (SIGINT, SIGTERM, SIGHUP)
    it stops the sweep like that signal (`Interrupted`; the rows so far are kept, a resume redoes the
    rest); killed by anything else (an FMU that crashed it, the OOM killer) its run is a failed row
    naming the signal, and a new worker takes its place. Closing stops the busy workers with SIGTERM
    (their runs are not recorded) and waits for all to exit, which removes their extracted FMUs."""

    def __init__(self, workers: int) -> None:
        self._size = workers
        self._workers: list[_Worker] = []

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        from multiprocessing.connection import wait

        pending = deque(tasks)
        busy: dict[_Worker, Task] = {}
        while pending or busy:
            while pending and len(busy) < self._size:
                worker = self._idle() or self._start()
                busy[worker] = task = pending.popleft()
                worker.send(task)
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
            for worker in [w for w in busy if w.conn in ready or w.process.sentinel in ready]:
                outcome = worker.receive()
                task = busy.pop(worker)
                if outcome is None:  # it died
                    yield self._died(worker, task)
                elif outcome.status == INTERRUPTED:
                    raise interrupts.Interrupted(int(outcome.figures.get("signal", signal.SIGINT)))
                else:
                    worker.busy = False
                    yield outcome

    def _idle(self) -> _Worker | None:
        return next((worker for worker in self._workers if not worker.busy), None)

    def _start(self) -> _Worker:
        worker = _Worker()
        self._workers.append(worker)
        return worker

    def _died(self, worker: _Worker, task: Task) -> Outcome:
        self._workers.remove(worker)
        code = worker.join()
        if code is not None and -code in interrupts.STOP_SIGNALS:
            raise interrupts.Interrupted(-code)
        how = interrupts.signal_name(-code) if code is not None and code < 0 else f"exit status {code}"
        fmu = task.scenario.plant.fmu
        return Outcome(task.run_id, "failed", f"the run crashed its worker process ({how}); FMU {fmu}", {})

    def close(self) -> None:
        workers, self._workers = self._workers, []
        for worker in workers:
            worker.stop()
        for worker in workers:
            worker.join()


class _Worker:
    """One worker process and the pipe to it; `busy` while it has a run."""

    def __init__(self) -> None:
        import multiprocessing

        context = multiprocessing.get_context("spawn")
        self.conn, theirs = context.Pipe()
        # its own TMPDIR folder, removed when it has exited: a worker that crashed cleans up nothing
        # (in the TMPDIR it would see: this process's tempfile module may have cached another)
        self.tmp = tempfile.mkdtemp(prefix="cosim-worker-", dir=os.environ.get("TMPDIR") or None)
        self.process = context.Process(target=serve, args=(theirs, self.tmp), daemon=True, name="cosim-sweep-worker")
        self.process.start()
        theirs.close()
        self.busy = False

    def send(self, task: Task) -> None:
        self.busy = True
        self.conn.send(task)

    def receive(self) -> Outcome | None:
        """Its outcome; None when it died (the pipe closed first)."""
        try:
            if self.conn.poll():
                outcome: Outcome = self.conn.recv()
                return outcome
        except (EOFError, OSError):
            pass
        return None

    def stop(self) -> None:
        """Ask it to exit: at once when idle, after stopping its run (SIGTERM) when busy."""
        with contextlib.suppress(OSError, ValueError):
            if self.busy and self.process.pid is not None:
                os.kill(self.process.pid, signal.SIGTERM)
            self.conn.send(None)  # read after the run it stops, if any

    def join(self, timeout: float = 30.0) -> int | None:
        self.process.join(timeout)
        if self.process.exitcode is None:  # stuck: no clean-up possible
            self.process.kill()
            self.process.join()
        self.conn.close()
        shutil.rmtree(self.tmp, ignore_errors=True)
        return self.process.exitcode


class DaskExecutor:
    """Runs on a Dask distributed cluster: a scheduler address, a Client or a (Local)Cluster."""

    def __init__(self, scheduler: Any) -> None:
        from distributed import Client

        # an address or a cluster object gets a client of its own; a client is the caller's
        self._own = not isinstance(scheduler, Client)
        self._client: Any = scheduler
        if self._own:
            self._client = Client(scheduler)  # type: ignore[no-untyped-call]  # distributed is untyped
        self._client.register_plugin(_session_plugin())  # again: replaces (and tears down) an earlier one

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        from distributed import as_completed

        futures = {}
        for task in tasks:
            futures[self._client.submit(run_task, task, pure=False)] = task
        try:
            for future in as_completed(futures):  # type: ignore[no-untyped-call]  # distributed is untyped
                try:
                    yield future.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the run crashed its workers
                    task = futures[future]
                    yield Outcome(task.run_id, "failed", f"{type(exc).__name__}: {exc}", {})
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
            close_sessions()

    return SessionPlugin()
