"""One run in a child process that this process supervises, so that an FMU that crashes the process
(a segmentation fault, an abort) cannot take the command down without a word.

The run is prepared here (controller, log names, the per-sample arrays in memory shared with the
child), then the child opens the FMU and runs the loop (`master.execute`) and sends its outcome back.
If the child dies instead, this process knows from the shared arrays every sample completed: it names
the FMU, the signal and the simulated time, repairs both logs (`cosim.recorders.repair`), writes the
summary .json (status "failed") and raises `master.RunFailed` (exit code 1). Stop signals that reach
this process (a terminal's Ctrl-C, SIGTERM, SIGHUP) are passed on to the child, which stops between
samples as an unsupervised run does. If this process is killed (SIGKILL), the child gets SIGTERM (Linux:
PR_SET_PDEATHSIG) and ends the same way. What the child extracts to TMPDIR goes to a private folder,
`cosim-run-<pid>-*`, removed at the end whatever happened (by the child if this process is gone; if
both were killed, by the next supervised run).

`master.run(..., isolated=True)` uses it (the `cosim run` command does). Where `os.fork` is missing
(Windows) the run is not isolated: `master.run` runs it in this process.
"""

from __future__ import annotations

import contextlib
import ctypes
import mmap
import os
import pickle
import select
import shutil
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from cosim import interrupts, master
from cosim.controller_fmu import ControllerInfo
from cosim.errors import FailureError
from cosim.summary import summarize

# Signals by which a crashing library kills its process; others mean the child was killed.
_CRASHES = {
    getattr(signal, n) for n in ("SIGSEGV", "SIGBUS", "SIGILL", "SIGFPE", "SIGABRT", "SIGSYS") if hasattr(signal, n)
}
_POLL_S = 0.1
_KILL_AFTER = 3  # stop signals passed on before the child is killed


AVAILABLE = hasattr(os, "fork")
"""Where a run can be isolated (not on Windows: `master.run` then runs it in this process)."""


class SharedArrays:
    """The run's arrays in one anonymous shared mapping: the child fills them, this process reads them."""

    def __init__(self) -> None:
        self.maps: list[mmap.mmap] = []

    def allocate(self, steps: int) -> dict[str, np.ndarray]:
        names = master.nan_arrays(0)
        block = mmap.mmap(-1, max(1, 8 * steps * len(names)))
        self.maps.append(block)
        flat = np.frombuffer(block, dtype=np.float64, count=steps * len(names))
        flat[:] = np.nan
        return {name: flat[i * steps : (i + 1) * steps] for i, name in enumerate(names)}


def execute(prepared: master.Prepared, progress: master.Progress | None = None) -> master.Outcome:
    """`master.execute` in a supervised child; `prepared`'s arrays from `SharedArrays.allocate`."""
    _remove_stale_workdirs()
    workdir = tempfile.mkdtemp(prefix=f"cosim-run-{os.getpid()}-")
    try:
        return _fork_and_wait(prepared, workdir, progress)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def _remove_stale_workdirs() -> None:
    """Remove the private TMPDIR folders of supervisors that died with their child (both killed by
    SIGKILL, a power loss): `cosim-run-<pid>-*` of a process that no longer exists."""
    for folder in Path(tempfile.gettempdir()).glob("cosim-run-*-*"):
        pid = folder.name.split("-")[2]
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(folder, ignore_errors=True)
        except OSError:  # another user's process: alive
            pass


def _fork_and_wait(prepared: master.Prepared, workdir: str, progress: master.Progress | None) -> master.Outcome:
    read_fd, write_fd = os.pipe()
    parent = os.getpid()
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, interrupts.STOP_SIGNALS)  # until each side is ready
    try:
        pid = os.fork()
    except BaseException:
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
        os.close(read_fd)
        os.close(write_fd)
        raise
    if pid == 0:
        os.close(read_fd)
        _child(prepared, workdir, write_fd, parent, old_mask)  # never returns
    os.close(write_fd)
    start = time.perf_counter()
    stops: list[int] = []  # the stop signals passed on
    try:
        payload = _wait(pid, read_fd, prepared, progress, old_mask, stops)
    finally:
        os.close(read_fd)
    if payload is not None:
        kind, value = payload
        if kind == "error":
            raise value
        outcome: master.Outcome = value
        if stops and outcome.signum is None:
            # passed on after the child had sent its outcome and exited (a zombie takes the signal and
            # loses it): as a stop that arrives while a complete run is finalised (master._execute)
            raise interrupts.Interrupted(stops[0])
        return outcome
    return _crashed(prepared, _status(pid), time.perf_counter() - start, stops)


def _wait(
    pid: int, fd: int, prepared: master.Prepared, progress: master.Progress | None, old_mask: Any, stops: list[int]
) -> tuple[str, Any] | None:
    """Pass stop signals on to the child and its progress on to `progress` until it closes the pipe;
    what it sent (None: it died first)."""

    def forward(signum: int, frame: object) -> None:
        # the first stops the run between samples, the second at once; a third means that the run
        # does not come back (an FMU that hangs in a call): its process is killed, its logs repaired
        stops.append(signum)
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signum if len(stops) < _KILL_AFTER else signal.SIGKILL)

    chunks: list[bytes] = []
    steps = prepared.noise.size
    with interrupts.handled(forward):
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
        while True:
            ready, _, _ = select.select([fd], [], [], _POLL_S)
            if ready:
                data = os.read(fd, 1 << 16)
                if not data:
                    break
                chunks.append(data)
            if progress is not None:
                progress(master._samples_done(prepared.arrays), steps)
    if not chunks:
        return None
    try:
        payload: tuple[str, Any] = pickle.loads(b"".join(chunks))
    except Exception:  # noqa: BLE001 - a child that died while writing its outcome
        return None
    return payload


def _status(pid: int) -> int:
    while True:
        try:
            return os.waitpid(pid, 0)[1]
        except ChildProcessError:
            return 0
        except KeyboardInterrupt:  # a stop signal now: the child is gone or going; wait for it
            continue


def _child(prepared: master.Prepared, workdir: str, fd: int, parent: int, old_mask: Any) -> None:
    """The run in the forked child: its outcome (or its error) pickled to `fd`, then exit at once."""
    code = 70
    try:
        os.setpgid(0, 0)  # its own group: a terminal's Ctrl-C reaches the supervisor only, which passes it on
        _die_with(parent)
        interrupts.install()
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
        tempfile.tempdir = workdir  # the extracted FMU goes where the supervisor cleans up
        payload: tuple[str, Any]
        try:
            payload = ("outcome", master.execute(prepared))
        except BaseException as exc:  # noqa: BLE001 - every error goes to the supervisor
            payload = ("error", _portable(exc))
        with os.fdopen(fd, "wb") as pipe:
            pickle.dump(payload, pipe)
        code = 0
    finally:
        if os.getppid() != parent:  # the supervisor was killed (SIGKILL): nobody else will clean up
            shutil.rmtree(workdir, ignore_errors=True)
        os._exit(code)  # no atexit handlers, no buffers of the supervisor's flushed twice


def _die_with(parent: int) -> None:
    """The child gets SIGTERM when the supervisor dies (SIGKILL included), where the system allows:
    it then stops between samples and finalises its logs as for any stop signal."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # it died before that
        os._exit(1)


def _portable(exc: BaseException) -> BaseException:
    """`exc` as it can cross to the supervisor: itself if it pickles, else a FailureError saying it;
    the child's traceback goes along as a note (shown with --debug)."""
    with contextlib.suppress(Exception):
        exc.add_note("".join(traceback.format_exception(exc)).rstrip())
    try:
        copy: BaseException = pickle.loads(pickle.dumps(exc))
        return copy
    except Exception:  # noqa: BLE001 - exceptions with other constructor arguments do not pickle
        return FailureError(f"{type(exc).__name__}: {exc}")


def _crashed(prepared: master.Prepared, status: int, wall: float, stops: list[int]) -> master.Outcome:
    """The child died: the summary from the shared arrays, both logs repaired, the .json written."""
    done = master._samples_done(prepared.arrays)
    when = f"after the sample at t = {(done - 1) * prepared.controller.dt:g} s" if done else "before its first sample"
    fmu = Path(prepared.plant[0]).name
    if isinstance(prepared.controller, ControllerInfo):  # a controller FMU ran in the child too
        fmu = f"{fmu} or {prepared.controller.path.name}"
    stopped = None
    if os.WIFSIGNALED(status):
        signum = os.WTERMSIG(status)
        name = interrupts.signal_name(signum)
        if len(stops) >= _KILL_AFTER and signum == signal.SIGKILL:
            stopped = stops[0]
            error = f"the run did not stop (the FMU {fmu} hangs?) and was killed at the stop signal {len(stops)} {when}"
        elif signum in _CRASHES:
            error = f"the FMU {fmu} crashed the run ({name}) {when}"
        else:
            error = f"the run (FMU {fmu}) was killed by {name} {when}"
    else:
        error = f"the run (FMU {fmu}) exited with status {os.WEXITSTATUS(status)} {when}"
    summary = summarize(prepared.summary, prepared.arrays, steps=done, wall_time_s=wall, error=error)
    return master.Outcome(summary, _repair_logs(summary), stopped)


def _repair_logs(summary: Any) -> str | None:
    """Repair the logs the child left and write the summary .json; the first error, if any."""
    from cosim.recorders import repair

    first = None
    for key in ("rrd", "mcap"):
        path = summary.logs.get(key)
        if path and Path(path).is_file():
            try:
                repair.repair(Path(path), summary.to_dict(), summary.error)
            except (OSError, ValueError) as exc:
                first = first or f"{path}: {exc}"
    path = summary.logs.get("summary")
    if path:
        try:
            master.write_atomically(Path(path), summary.to_json() + "\n")
        except OSError as exc:
            first = first or f"the summary {path} could not be written: {exc}"
    return first
