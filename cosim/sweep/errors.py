"""How a sweep ends badly: bad input before any run (2), or runs that failed (1, after every other
run was done and recorded; a worker that crashed is one failed run, and a new worker takes over)."""

from __future__ import annotations

from cosim.errors import FailureError, InputError


class SweepError(InputError):
    """A sweep that cannot start: a bad --vary item, or an output folder of another sweep."""


class RunsFailed(FailureError):
    """The sweep went through, but some of its runs failed (their rows say why): exit code 1."""
