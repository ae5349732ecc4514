"""A small uniform driver for the plant FMUs, FMI 2.0 and 3.0 alike, through FMPy's low-level classes.

`Sim` keeps every message the FMU sends to the logger callback in `messages`. Each plant's harness
(linear_motor_harness.py, flexible_axis_harness.py) names its input and outputs.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave
from fmpy.logging import addLoggerProxy

VERSIONS = (2, 3)
_LIBC = ctypes.CDLL(None)
_LIBC.calloc.restype = ctypes.c_void_p
_LIBC.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_LIBC.free.argtypes = [ctypes.c_void_p]


class Sim:
    """One FMU instance, FMI 2.0 or 3.0, addressed by variable name; `run` drives the input `input_name`
    and returns the `outputs`."""

    def __init__(
        self,
        unzip_dir: Path,
        description,
        version: int,
        input_name: str,
        outputs: tuple[str, ...],
        start_time: float = 0.0,
    ):
        self.version = version
        self.input_name = input_name
        self.output_names = outputs
        self.messages: list[tuple[int, str]] = []
        self.variables = {v.name: v for v in description.modelVariables}
        self.enumerations = {
            t.name: {item.name: int(item.value) for item in t.items} for t in description.typeDefinitions
        }
        self.time = start_time
        kwargs = dict(
            guid=description.guid,
            unzipDirectory=str(unzip_dir),
            modelIdentifier=description.coSimulation.modelIdentifier,
            instanceName="test",
        )
        if version == 2:
            self.fmu = FMU2Slave(**kwargs)
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(self._log2)
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_LIBC.calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_LIBC.free)
            addLoggerProxy(ctypes.byref(callbacks))
            self._callbacks = callbacks
            self.fmu.instantiate(callbacks=callbacks)
        else:
            self.fmu = FMU3Slave(**kwargs)
            self.fmu.instantiate(logMessage=self._log3)
        self._freed = False

    def _log2(self, env, name, status, category, message):
        self.messages.append((status, message.decode()))

    def _log3(self, env, status, category, message):
        self.messages.append((status, message.decode()))

    def set(self, name: str, value) -> None:
        v = self.variables[name]
        if v.type == "Enumeration" and isinstance(value, str):
            value = self.enumerations[v.declaredType.name][value]
        vr = [v.valueReference]
        if v.type in ("Real", "Float64"):
            (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)(vr, [float(value)])
        elif v.type == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        else:
            (self.fmu.setInteger if self.version == 2 else self.fmu.setInt64)(vr, [int(value)])

    def get(self, name: str):
        v = self.variables[name]
        vr = [v.valueReference]
        if v.type in ("Real", "Float64"):
            return (self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(vr)[0]
        if v.type == "Boolean":
            return bool(self.fmu.getBoolean(vr)[0])
        return (self.fmu.getInteger if self.version == 2 else self.fmu.getInt64)(vr)[0]

    def outputs(self) -> tuple:
        return tuple(self.get(name) for name in self.output_names)

    def initialise(self) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=self.time)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=self.time)
        self.fmu.exitInitializationMode()

    def step(self, h: float, current_time: float | None = None) -> None:
        t = self.time if current_time is None else current_time
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        self.time = t + h

    def run(self, u_values, h: float) -> list[tuple]:
        """Apply u_values[k] to the input over [t_k, t_k + h); return the outputs after each step."""
        rows = []
        for u in u_values:
            self.set(self.input_name, u)
            self.step(h)
            rows.append(self.outputs())
        return rows

    def refused(self, action) -> tuple[int, str]:
        """Run `action`, which must fail with an FMI status > warning; return (status, last message)."""
        before = len(self.messages)
        with pytest.raises(FMICallException) as caught:
            action()
        new = self.messages[before:]
        return caught.value.status, (new[-1][1] if new else "")

    def free(self) -> None:
        if not self._freed:
            self._freed = True
            self.fmu.freeInstance()
