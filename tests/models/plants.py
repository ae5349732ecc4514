"""The plants under test, by name: each one's harness module (its input, outputs and test inputs)."""

from __future__ import annotations

from types import ModuleType

import flexible_axis_harness
import linear_motor_harness

HARNESSES: dict[str, ModuleType] = {"linear_motor": linear_motor_harness, "flexible_axis": flexible_axis_harness}
PLANTS: tuple[str, ...] = tuple(HARNESSES)
