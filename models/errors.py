"""Exceptions of the models package."""

from __future__ import annotations


class BuildError(RuntimeError):
    """An FMU could not be built: no C compiler, a compile error, or inconsistent plant sources.

    The message is one line that says what failed and what to do.
    """
