"""The two ways a sweep stops: bad input before any run, or a worker process that died."""

from __future__ import annotations

from cosim.errors import FailureError, InputError


class SweepError(InputError):
    """A sweep that cannot start: a bad --vary item, or an output folder of another sweep."""


class SweepFailed(FailureError):
    """The sweep stopped (a worker process died); the rows written so far stay, start it again to resume."""
