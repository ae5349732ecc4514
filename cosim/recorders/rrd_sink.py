"""Calls into the Rerun SDK that wait for a file sink, each with a bound.

rerun-sdk 0.41 waits without a bound in save() (for the new sink's first flush), in flush() without
a timeout, in disconnect() and in its own handler at exit whenever its file writer stops taking data:
on a full disk (the writer thread ends on the failed write, and a flush queued behind that write is
never answered) or on a pipe or share that nobody drains. flush(timeout_sec=...) raises RuntimeError
on a timeout, as on a failure; the other calls have no timeout, so they run in a daemon thread waited
for a bounded time (`within`). A stream left waiting in such a thread must outlive the process (the
SDK disconnects a stream it frees, which would block), and the SDK's handler at exit is then bounded
too (`bound_exit`).
"""

from __future__ import annotations

import atexit
import functools
import threading
from collections.abc import Callable

import rerun as rr

# Seconds a flush of a recording's stream may wait for its file writer. On a working disk a flush
# takes 0.3-0.8 ms (the recorder flushes every 10 batches: 0.4 MB at 100 Hz with N_max = 80; tested
# below 50 ms); a writer that has not done in 5 s is stuck, and stays so (see above).
FLUSH_TIMEOUT_S = 5.0
# Seconds for the last flush and the end of a file (disconnect()), and for each flush of the file
# written again with its footer (up to 256 merged chunks, some MB). Longer than a periodic flush:
# written at once, on what may be a slow disk; short enough that an interrupted run still exits soon.
CLOSE_TIMEOUT_S = 10.0
# Seconds to wait for the end of a stream already given up: a writer that stopped on an error ends at
# once, a stuck one does not end anyway.
GIVEN_UP_WAIT_S = 0.5
# Seconds the SDK's handler at exit may take once a stream was left waiting: it disconnects every
# recording, each without a bound, and would wait for that one forever.
EXIT_TIMEOUT_S = 2.0


def within(seconds: float, call: Callable[[], object]) -> tuple[bool, Exception | None]:
    """`call()` in a daemon thread, waited for at most `seconds`: whether it ended, and what it raised.
    A thread that does not end keeps what `call` refers to, and the SDK's handler at exit is bounded."""
    raised: list[Exception] = []

    def run() -> None:
        try:
            call()
        except Exception as exc:  # noqa: BLE001 - handed to the caller
            raised.append(exc)

    thread = threading.Thread(target=run, name="rrd-sink", daemon=True)
    thread.start()
    thread.join(seconds)
    if thread.is_alive():
        bound_exit()
    return not thread.is_alive(), raised[0] if raised else None


@functools.cache  # once per process
def bound_exit() -> None:
    """The SDK's handler at exit replaced by the same in a thread waited for at most `EXIT_TIMEOUT_S`:
    a stream that never ends must not keep the process from exiting."""
    rr.unregister_shutdown()
    atexit.register(_shutdown_within, EXIT_TIMEOUT_S)


def _shutdown_within(timeout_s: float) -> None:
    try:
        closer = threading.Thread(target=rr.rerun_shutdown, name="rerun-shutdown", daemon=True)
        closer.start()
    except RuntimeError:  # no new threads this late in the interpreter's exit: skip the SDK's shutdown
        return
    closer.join(timeout_s)
