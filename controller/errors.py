"""Exceptions of the controller package.

Every error derives from :class:`ControllerError`, itself a ``ValueError``, and its message names the
object, the expected and the actual value.
"""

from __future__ import annotations


class ControllerError(ValueError):
    """Base class of every error raised by :mod:`controller`."""


class ShapeError(ControllerError):
    """A matrix or vector has the wrong shape, e.g. ``B: expected (2, 1) but found (1, 2)``."""


class ModelError(ControllerError):
    """A model property the controller needs does not hold (observability, D = 0, ...)."""


class OffsetFreeError(ModelError):
    """The disturbance model fails the offset-free condition rank [I - A, -Bd; C, Cd] = n + nd."""


class TargetError(ControllerError):
    """The steady-state target system of Eq. (5) is singular (or not square)."""


class EstimatorError(ControllerError):
    """The estimator gain cannot be designed or does not fit the model."""


class SettingsError(ControllerError):
    """A settings field has an invalid value."""
