"""How a sweep ends badly: bad input before any run (2), a worker process that died (1), or runs
that failed (1, after every other run was done and recorded)."""

from __future__ import annotations

from cosim.errors import FailureError, InputError


class SweepError(InputError):
    """A sweep that cannot start: a bad --vary item, or an output folder of another sweep."""


class SweepFailed(FailureError):
    """The sweep stopped (a worker process died); the rows written so far stay, start it again to resume."""


class RunsFailed(FailureError):
    """The sweep went through, but some of its runs failed (their rows say why): exit code 1."""
