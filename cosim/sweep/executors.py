"""How runs reach a worker, the only code that knows: local worker processes or a Dask cluster. Both
send the same `worker.run_task`; an executor yields the outcomes as they arrive, in any order.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from typing import Any, Protocol

from cosim.sweep.errors import SweepFailed
from cosim.sweep.worker import Outcome, Task, close_sessions, run_task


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
    """Worker processes on this machine, each with its own session (spawned: safe with threads in
    the caller, such as a progress bar's)."""

    def __init__(self, workers: int) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"), initializer=_init_local_worker
        )

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        futures = [self._pool.submit(run_task, task) for task in tasks]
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
    util.Finalize(None, close_sessions, exitpriority=10)  # run when the worker process exits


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
