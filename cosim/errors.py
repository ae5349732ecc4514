"""The base of every error the cosim package raises on purpose, and the exit code each one means.

The CLI turns a :class:`CosimError` into one line ``Error: ...`` and ``exit_code``; anything else is a
bug and shows its traceback. ``controller`` and ``models`` import nothing of cosim and keep their own
bases (``ControllerError``: bad input, 2; ``BuildError``: a failed build, 1), mapped in the CLI.
Work stopped by signal N exits with 128 + N (:mod:`cosim.interrupts`).
"""

from __future__ import annotations

__all__ = ["CosimError", "InputError", "FailureError", "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT"]

EXIT_OK = 0
EXIT_FAILED = 1
"""A run, an experiment, a sweep or the viewer failed; the logs written so far are kept."""
EXIT_BAD_INPUT = 2
"""Bad input: usage, a scenario, an FMU file, a model file, a sweep's grid."""


class CosimError(Exception):
    """Base class of the errors raised by :mod:`cosim`."""

    exit_code: int = EXIT_FAILED


class InputError(CosimError, ValueError):
    """The input is wrong (caught before any work was done); the message names what and where."""

    exit_code = EXIT_BAD_INPUT


class FailureError(CosimError, RuntimeError):
    """Valid input, but the work failed on the way (an FMU status, a worker that died, a full disk)."""

    exit_code = EXIT_FAILED
