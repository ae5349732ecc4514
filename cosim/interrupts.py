"""Stop signals (SIGINT, SIGTERM, SIGHUP) as one exception, and the exit code each one means.

SIGINT (Ctrl-C), SIGTERM (what `timeout`, systemd, Slurm and Dask send) and SIGHUP (a closed
terminal) all stop the work the same way: an `Interrupted` exception (a KeyboardInterrupt, so that
`except Exception` never swallows it) is raised in the main thread, every `finally` runs (logs are
finalised, extracted FMUs removed), and the process exits with 128 + the signal number, the shell's
convention: 130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP. This module imports nothing heavy: the
console script installs the handlers before it imports the CLI.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

STOP_SIGNALS: tuple[int, ...] = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def exit_code(signum: int) -> int:
    """The exit code of work stopped by `signum`: 128 + its number."""
    return 128 + int(signum)


class Interrupted(KeyboardInterrupt):
    """The work was stopped by a signal (`signum`)."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal_name(signum))
        self.signum = int(signum)

    def __reduce__(self) -> tuple[type, tuple[int]]:  # pickled across processes with its signal
        return (Interrupted, (self.signum,))


def signum_of(exc: BaseException) -> int:
    """The signal behind a KeyboardInterrupt (or click's Abort made of one): SIGINT unless told."""
    for e in (exc, exc.__cause__, exc.__context__):
        if isinstance(e, Interrupted):
            return e.signum
    return int(signal.SIGINT)


def _raise(signum: int, frame: FrameType | None) -> None:
    raise Interrupted(signum)


def install() -> None:
    """Make every stop signal raise `Interrupted` in the main thread (the console script calls it)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in STOP_SIGNALS:
        if signal.getsignal(signum) is not signal.SIG_IGN:  # e.g. SIGHUP under nohup stays ignored
            signal.signal(signum, _raise)


@contextmanager
def handled(handler: signal._HANDLER) -> Iterator[None]:
    """`handler` for every stop signal for the duration (main thread only; elsewhere nothing)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}
    for signum, old in previous.items():
        if old is not signal.SIG_IGN:
            signal.signal(signum, handler)
    try:
        yield
    finally:
        for signum, old in previous.items():
            if old is not None:
                signal.signal(signum, old)


class Deferred:
    """Signals that arrived while they were deferred (`deferred()`): the first one's number."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def note(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum


@contextmanager
def deferred() -> Iterator[Deferred]:
    """Stop signals only noted for the duration: what must be written whole (the summary, the end
    of the logs) is not cut off by a second Ctrl-C. The caller decides what a noted signal means."""
    note = Deferred()
    with handled(note.note):
        yield note


@contextmanager
def after_imports() -> Iterator[None]:
    """Stop signals noted for the duration and raised as `Interrupted` at its end: for the imports of
    numpy, scipy, fmpy and the rest, whose import-time code is not written for a KeyboardInterrupt.
    Measured under load with SIGINT at random moments of `cosim run` (about 1 in 100 runs each): one
    landed in scipy's pybind11 module half registered (an ImportError and a traceback, exit 1), one in
    a callback of importlib's module locks (printed as ignored, and the run went on to exit 0), one was
    lost inside a register() at import (exit 0, nothing said). An import is not cut short; it takes
    about a second."""
    with deferred() as note:
        yield
    if note.signum is not None:
        raise Interrupted(note.signum)


class StopRequest:
    """A stop signal (SIGINT, SIGTERM, SIGHUP) becomes a request that the loop honours between samples,
    so that no recorder is cut off in the middle of writing a batch; a second one interrupts at once,
    except while the logs are finalised (`finalising`), when it is only noted."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.finalising = False

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def handler(self, signum: int, frame: object) -> None:
        if self.finalising:
            self.signum = self.signum or signum
        elif self.signum is None:
            self.signum = signum
        else:
            raise Interrupted(signum)
