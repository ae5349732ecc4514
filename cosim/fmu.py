"""The plant as a co-simulation FMU (FMI 2.0 or 3.0), through fmpy.

Variable names are resolved to value references once, when the plant is opened; every FMI call of the
loop then goes through `_call`, the one place that turns a bad status into a `PlantError` naming the
call, the status, the time and the FMU's last log message. The hot path reuses preallocated ctypes
buffers: fmpy's `getReal`/`setReal` allocate new ones on every call.
"""

from __future__ import annotations

import ctypes
import difflib
import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fmpy.fmi1 import FMICallException

from cosim.errors import FailureError
from cosim.fmu_archive import FmuFileError, binary_entry, check_archive, describe, extract, release

if TYPE_CHECKING:
    from cosim.scenario import Scenario

__all__ = ["FmuFileError", "Mapping", "Outputs", "Plant", "PlantError", "describe", "map_variables", "unit_of"]

STATUS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")

# The unit each role must have where the FMU declares one (the master converts nothing).
ROLE_UNITS = {"input": "A", "position": "m", "velocity": "m/s", "disturbance": "A"}


class PlantError(FailureError):
    """The FMU failed during a run (a bad status, a NaN output)."""


@dataclass(frozen=True, slots=True)
class Mapping:
    """FMU variable names by role; optional roles may be None."""

    input: str = "u"
    position: str = "position"
    velocity: str | None = "velocity"
    disturbance: str | None = "disturbance"


def map_variables(
    scenario: Scenario,
    *,
    input: str | None = None,
    position: str | None = None,
    velocity: str | None = None,
    disturbance: str | None = None,
) -> Scenario:
    """`scenario` with its plant's FMU variables named here (None: as the scenario names them). Naming
    the input or the position maps another FMU, whose optional outputs are then only those named too."""
    if input is None and position is None and velocity is None and disturbance is None:
        return scenario
    names = {"velocity": "", "disturbance": ""} if input is not None or position is not None else {}
    names |= {role: name for role, name in (("input", input), ("position", position)) if name}
    names |= {role: name for role, name in (("velocity", velocity), ("disturbance", disturbance)) if name is not None}
    plant = scenario.plant
    return replace(scenario, plant=replace(plant, variables=replace(plant.variables, **names)))


@dataclass(frozen=True, slots=True)
class Outputs:
    position: float
    velocity: float  # NaN when the FMU has no velocity output
    disturbance: float  # NaN when the FMU has no disturbance output


_REAL_TYPES = ("Real", "Float64", "Float32")
_INTEGER_TYPES = ("Integer", "Int32", "Int64", "UInt32", "Int16", "Int8", "UInt8", "UInt16", "UInt64")


def unit_of(var: Any) -> str | None:
    """The unit of a model variable: its own, else its declared type's (None when neither has one)."""
    return var.unit or getattr(var.declaredType, "unit", None)


def _variables_text(md: Any, causalities: tuple[str, ...]) -> str:
    names = [v.name for v in md.modelVariables if v.causality in causalities]
    return ", ".join(names) if names else "none"


class Plant:
    """A co-simulation FMU instance stepped by the master. Use as a context manager."""

    def __init__(
        self,
        path: Path,
        mapping: Mapping = Mapping(),
        parameters: dict[str, Any] | None = None,
        *,
        start_time: float = 0.0,
        instance_name: str = "plant",
    ) -> None:
        self.path = Path(path)
        md = describe(self.path)
        if md.fmiVersion not in ("2.0", "3.0"):
            raise FmuFileError(f"{self.path.name}: FMI version {md.fmiVersion} is not supported, expected 2.0 or 3.0")
        if md.coSimulation is None:
            raise FmuFileError(f"{self.path.name} is a Model Exchange FMU only; the master needs a co-simulation FMU")
        self.md = md
        self.fmi_version = int(md.fmiVersion[0])
        self.messages: list[str] = []
        self._by_name = {v.name: v for v in md.modelVariables}
        self.mapping = mapping
        self._vr_u = self._resolve(mapping.input, "input", ("input",))
        optional = ((mapping.velocity, "velocity"), (mapping.disturbance, "disturbance"))
        outputs = [(mapping.position, "position"), *((name, role) for name, role in optional if name)]
        roles = [role for _, role in outputs]
        self._index_velocity = roles.index("velocity") if "velocity" in roles else None
        self._index_disturbance = roles.index("disturbance") if "disturbance" in roles else None
        self._out_vrs = [self._resolve(name, role, ("output", "local")) for name, role in outputs]
        self._parameters = self._resolve_parameters(parameters or {})
        check_archive(self.path, md)

        self.time = start_time
        self._unzipdir = tempfile.mkdtemp(prefix="cosim-fmu-")
        self._fmu: Any = None
        self._initialised = False
        try:
            self._open(instance_name, start_time)
        except BaseException:
            self.close()
            raise

    # -- set-up, before the loop -------------------------------------------------------------------

    def _resolve(self, name: str, role: str, causalities: tuple[str, ...]) -> int:
        """The value reference of the real variable `name` for `role`; its causality and unit checked."""
        var = self._by_name.get(name)
        wanted = "inputs" if role == "input" else "outputs"
        if var is None:
            close = difflib.get_close_matches(name, [v.name for v in self._having(causalities)], n=3)
            hint = f"; close names: {', '.join(close)}" if close else ""
            raise FmuFileError(
                f"{self.path.name} has no variable {name!r} for the {role}{hint} "
                f"({wanted} it has: {_variables_text(self.md, causalities)})"
            )
        if var.causality not in causalities:
            raise FmuFileError(
                f"{self.path.name}: variable {name!r} for the {role} has causality {var.causality!r}, "
                f"expected {' or '.join(causalities)} ({wanted} it has: {_variables_text(self.md, causalities)})"
            )
        if var.type not in ("Real", "Float64"):
            raise FmuFileError(f"{self.path.name}: variable {name!r} for the {role} is {var.type}, expected a real")
        unit = unit_of(var)
        if unit and unit != ROLE_UNITS[role]:
            fitting = ", ".join(f"{v.name} [{unit_of(v) or 'no unit'}]" for v in self._having(causalities))
            raise FmuFileError(
                f"{self.path.name}: variable {name!r} for the {role} has unit {unit!r}, expected {ROLE_UNITS[role]!r} "
                f"({wanted} it has: {fitting or 'none'})"
            )
        return int(var.valueReference)

    def _having(self, causalities: tuple[str, ...]) -> list[Any]:
        return [v for v in self.md.modelVariables if v.causality in causalities]

    def _resolve_parameters(self, parameters: dict[str, Any]) -> list[tuple[Any, Any]]:
        resolved = []
        for name, value in parameters.items():
            var = self._by_name.get(name)
            if var is None:
                close = difflib.get_close_matches(name, list(self._by_name), n=3)
                hint = f"; close names: {', '.join(close)}" if close else ""
                raise FmuFileError(
                    f"{self.path.name} has no parameter {name!r}{hint} "
                    f"(parameters it has: {_variables_text(self.md, ('parameter', 'structuralParameter'))})"
                )
            if var.causality not in ("parameter", "structuralParameter", "input"):
                raise FmuFileError(
                    f"{self.path.name}: {name!r} has causality {var.causality!r} and cannot be set, "
                    "expected a parameter"
                )
            resolved.append((var, self._coerce(var, value)))
        return resolved

    def _coerce(self, var: Any, value: Any) -> Any:
        """`value` as the FMU variable's type wants it, or an FmuFileError saying what was expected."""
        kind = var.type
        if kind == "Enumeration":
            return self._enumeration(var, value)
        if kind == "String":
            return str(value)
        if kind in _REAL_TYPES:
            expected, fits = "a number", isinstance(value, (int, float)) and not isinstance(value, bool)
        elif kind in _INTEGER_TYPES:
            expected, fits = "an integer", isinstance(value, int) and not isinstance(value, bool)
        elif kind == "Boolean":
            expected, fits = "true or false", isinstance(value, bool)
        else:
            raise FmuFileError(f"{self.path.name}: parameter {var.name!r} has type {kind}, which the master cannot set")
        if not fits:
            raise FmuFileError(f"{self.path.name}: parameter {var.name!r} = {value!r}, expected {expected}")
        return float(value) if kind in _REAL_TYPES else value

    def _enumeration(self, var: Any, value: Any) -> int:
        """An enumeration item given by its name or its value, as its value."""
        items = {item.name: int(item.value) for item in var.declaredType.items}
        if isinstance(value, str) and value in items:
            return items[value]
        if isinstance(value, int) and not isinstance(value, bool) and value in items.values():
            return value
        raise FmuFileError(f"{self.path.name}: parameter {var.name!r} = {value!r}, expected one of {', '.join(items)}")

    def _log(self, status: int, category: bytes | str | None, message: bytes | str | None) -> None:
        def text(b: bytes | str | None) -> str:
            return b.decode("utf-8", "replace") if isinstance(b, bytes) else (b or "")

        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.messages.append(f"[{label}] {text(category)}: {text(message)}".replace(": : ", ": "))
        del self.messages[:-50]  # keep the last few: enough to explain a failure

    def _open(self, instance_name: str, start_time: float) -> None:
        extract(self.path, self._unzipdir)
        md = self.md
        args = dict(
            guid=md.guid,
            unzipDirectory=self._unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        if self.fmi_version == 2:
            from fmpy.fmi1 import calloc, free
            from fmpy.fmi2 import (
                FMU2Slave,
                fmi2CallbackAllocateMemoryTYPE,
                fmi2CallbackFreeMemoryTYPE,
                fmi2CallbackFunctions,
                fmi2CallbackLoggerTYPE,
            )
            from fmpy.logging import addLoggerProxy

            self._fmu = self._load(FMU2Slave, args)
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: self._log(status, cat, msg))
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(ctypes.byref(callbacks))
            self._callbacks = callbacks  # keep alive as long as the instance
            self._call("fmi2Instantiate", lambda: self._fmu.instantiate(callbacks=callbacks, loggingOn=True))
            self._call("fmi2SetupExperiment", lambda: self._fmu.setupExperiment(startTime=start_time))
        else:
            from fmpy.fmi3 import FMU3Slave

            self._fmu = self._load(FMU3Slave, args)
            self._call(
                "fmi3InstantiateCoSimulation",
                lambda: self._fmu.instantiate(
                    loggingOn=True, logMessage=lambda env, status, cat, msg: self._log(status, cat, msg)
                ),
            )
        self._initialise(start_time)
        self._prepare_hot_path()

    def _load(self, slave: Callable[..., Any], args: dict[str, Any]) -> Any:
        try:
            return slave(**args)
        except Exception as exc:  # noqa: BLE001 - fmpy and ctypes raise plain Exceptions and OSErrors
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise FmuFileError(f"{self.path.name}: cannot load {binary_entry(self.md)}: {reason}") from None

    def _initialise(self, start_time: float) -> None:
        for var, value in self._parameters:  # fixed and tunable parameters alike go in before initialisation
            self._set(var, value)
        if self.fmi_version == 2:
            self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)
            self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)
        else:
            self._call("fmi3EnterInitializationMode", lambda: self._fmu.enterInitializationMode(startTime=start_time))
            self._call("fmi3ExitInitializationMode", self._fmu.exitInitializationMode)
        self._initialised = True
        self.time = start_time

    def reset(self, parameters: dict[str, Any] | None = None, *, start_time: float = 0.0) -> None:
        """Start over with new parameters, reusing the loaded FMU: no new extraction or library load
        (loading the same library again and again is a known source of crashes in long sweeps)."""
        resolved = self._resolve_parameters(parameters or {})
        self.time = start_time  # before any call: errors of this run name this run's time
        name = "fmi2Reset" if self.fmi_version == 2 else "fmi3Reset"
        self._call(name, self._fmu.reset)
        self._initialised = False
        self._parameters = resolved
        self.messages.clear()
        if self.fmi_version == 2:
            self._call("fmi2SetupExperiment", lambda: self._fmu.setupExperiment(startTime=start_time))
        self._initialise(start_time)

    def _set(self, var: Any, value: Any) -> None:
        # fmpy's setters are named after the FMI types; an enumeration is set as an integer
        kind = var.type if var.type != "Enumeration" else ("Integer" if self.fmi_version == 2 else "Int64")
        fmu, vr = self._fmu, [var.valueReference]
        self._call(
            f"fmi{self.fmi_version}Set{kind}({var.name}={value!r})", lambda: getattr(fmu, f"set{kind}")(vr, [value])
        )

    def _prepare_hot_path(self) -> None:
        """The loop's three calls: the library's own functions on preallocated ctypes arguments, without
        fmpy's wrappers or ctypes argument conversion (they cost 0.4-1.5 us a call) and without
        releasing the GIL (PyDLL: the calls are short and never block). Each returns the FMI status."""
        lib = ctypes.PyDLL(os.path.join(self._unzipdir, binary_entry(self.md)))  # the loaded library again
        comp = ctypes.c_void_p(self._fmu.component)
        n = len(self._out_vrs)
        vr_out, count = (ctypes.c_uint * n)(*self._out_vrs), ctypes.c_size_t(n)
        self._values = (ctypes.c_double * n)()
        vr_in, one = (ctypes.c_uint * 1)(self._vr_u), ctypes.c_size_t(1)
        self._u = (ctypes.c_double * 1)()
        values, u = self._values, self._u
        t_now, h_now = ctypes.c_double(), ctypes.c_double()
        if self.fmi_version == 2:
            get, put, do_step, last = lib.fmi2GetReal, lib.fmi2SetReal, lib.fmi2DoStep, ctypes.c_int(1)
            self._get: Callable[[], int] = lambda: get(comp, vr_out, count, values)
            self._put: Callable[[], int] = lambda: put(comp, vr_in, one, u)

            def advance(t: float, h: float) -> int:
                t_now.value, h_now.value = t, h
                return int(do_step(comp, t_now, h_now, last))

            self._names = ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")
        else:
            get, put, do_step = lib.fmi3GetFloat64, lib.fmi3SetFloat64, lib.fmi3DoStep
            self._get = lambda: get(comp, vr_out, count, values, count)
            self._put = lambda: put(comp, vr_in, one, u, one)
            flags = [ctypes.c_bool() for _ in range(3)]
            refs = (ctypes.c_bool(True), *(ctypes.byref(f) for f in flags), ctypes.byref(ctypes.c_double()))
            self._step_flags = flags

            def advance(t: float, h: float) -> int:
                t_now.value, h_now.value = t, h
                status = int(do_step(comp, t_now, h_now, *refs))
                if status <= 1 and flags[1].value:
                    raise PlantError(f"{self.path.name} asked to terminate the simulation at t = {t + h:g} s")
                return status

            self._names = ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3DoStep")
        self._advance = advance

    # -- the loop ------------------------------------------------------------------------------------

    def _call(self, name: str, fn: Callable[..., Any], *args: Any) -> Any:
        """The one choke point: run an FMI call and turn a bad status into a PlantError."""
        try:
            return fn(*args)
        except FMICallException as exc:
            label = STATUS[exc.status] if 0 <= exc.status < len(STATUS) else str(exc.status)
            last = f": {self.messages[-1]}" if self.messages else ""
            raise PlantError(f"{name} returned {label} at t = {self.time:g} s{last}") from None
        except PlantError:
            raise
        except Exception as exc:  # fmpy raises plain Exceptions (e.g. instantiate returned NULL)
            last = f": {self.messages[-1]}" if self.messages else ""
            raise PlantError(f"{name} failed at t = {self.time:g} s: {exc}{last}") from None

    def _failed(self, index: int, status: int) -> None:
        """The PlantError of a hot-path call that returned `status` (worse than a warning)."""
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        last = f": {self.messages[-1]}" if self.messages else ""
        raise PlantError(f"{self._names[index]} returned {label} at t = {self.time:g} s{last}")

    def read(self) -> Outputs:
        status = self._get()
        if status > 1:
            self._failed(0, status)
        values = self._values
        position = values[0]
        if not math.isfinite(position):
            raise PlantError(f"{self.path.name}: output {self.mapping.position!r} is {position} at t = {self.time:g} s")
        iv, id_ = self._index_velocity, self._index_disturbance
        return Outputs(position, math.nan if iv is None else values[iv], math.nan if id_ is None else values[id_])

    def set_input(self, u: float) -> None:
        self._u[0] = u
        status = self._put()
        if status > 1:
            self._failed(1, status)

    def step(self, h: float) -> None:
        t = self.time
        status = self._advance(t, h)
        if status > 1:
            self._failed(2, status)
        self.time = t + h

    # -- tear-down -----------------------------------------------------------------------------------

    def close(self) -> None:
        """Terminate and free the instance and remove the extracted folder; safe to call twice."""
        fmu, self._fmu = self._fmu, None
        release(fmu, self._initialised, self._unzipdir)

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
