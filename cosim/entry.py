"""The `cosim` console script (and `python -m cosim`): stop signals are handled before the CLI is
imported, so that Ctrl-C, SIGTERM or SIGHUP at any moment give one line and exit 128 + the signal.

This module imports nothing but what the interpreter has already loaded (os, sys): until main()
installs the handlers a stop signal is Python's own KeyboardInterrupt, with a traceback. `typing`
here took 6.9 ms of that window, and a SIGINT 0.06 s after the start on a loaded machine landed in
it (exit -2 and a traceback; 1 of 120 runs at random delays under 3 CPU hogs)."""

from __future__ import annotations

import os
import sys


def _stopped_while_starting(exc: BaseException) -> None:
    from cosim import interrupts

    signum = interrupts.signum_of(exc)
    sys.stderr.write(f"Error: interrupted by {interrupts.signal_name(signum)} while starting\n")
    sys.stderr.flush()


def _unraisable_while_starting(unraisable: sys.UnraisableHookArgs) -> None:
    """A stop signal that lands in a callback of the import machinery (a weakref's `cb` of
    importlib's module locks) cannot propagate: Python would print it with a traceback and go on.
    While starting there is nothing to clean up yet, so it ends the process with the one line."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt):
        from cosim import interrupts

        _stopped_while_starting(unraisable.exc_value)
        os._exit(interrupts.exit_code(interrupts.signum_of(unraisable.exc_value)))
    sys.__unraisablehook__(unraisable)


def main() -> None:
    previous = sys.unraisablehook
    sys.unraisablehook = _unraisable_while_starting
    try:
        from cosim import interrupts

        interrupts.install()
        from cosim.cli import main as cli_main
    except KeyboardInterrupt as exc:  # while Python imports the command line
        from cosim import interrupts

        _stopped_while_starting(exc)
        sys.exit(interrupts.exit_code(interrupts.signum_of(exc)))
    finally:
        sys.unraisablehook = previous
    cli_main()
