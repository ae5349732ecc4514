"""Offset-free energy-optimal MPC (Wang and Swevers) and its two baselines: pure numpy/scipy and QP solvers."""

from .base import KINDS, Controller, ControlStep, make_controller
from .errors import ControllerError, EstimatorError, ModelError, OffsetFreeError, SettingsError, ShapeError, TargetError
from .estimator import PAPER_ESTIMATOR_GAIN, bandwidth_poles
from .model import PAPER_MODEL, LTIModel, augment
from .reference import Move, Reference, reference_at
from .settings import BACKENDS, ControllerSettings, EstimatorSettings
from .target import TargetCalculator

__all__ = [
    "LTIModel",
    "PAPER_MODEL",
    "PAPER_ESTIMATOR_GAIN",
    "Move",
    "Reference",
    "reference_at",
    "ControllerSettings",
    "EstimatorSettings",
    "make_controller",
    "KINDS",
    "BACKENDS",
    "ControlStep",
    "Controller",
    "TargetCalculator",
    "augment",
    "bandwidth_poles",
    "ControllerError",
    "ShapeError",
    "ModelError",
    "OffsetFreeError",
    "TargetError",
    "EstimatorError",
    "SettingsError",
]
