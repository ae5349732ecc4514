"""A controller FMU (built by `cosim export`) stepped by the master in place of the Python controller.

`read_info` reads what the FMU is (kind, scenario, sample time, sizes) from its archive; `ControllerFmu`
is the fmpy adapter: names resolved to value references once, then per sample one call sets the
measured position (the move request's inputs only when a new move is requested), one `doStep`
computes the sample at its start, and one call each reads the real and the integer outputs, all
through raw ctypes calls on preallocated buffers. Every call passes `_check`, the one place that
turns a bad status into a `ControllerFmuError` naming the call, the status, the time and the FMU's
last message. The master's loop for this path is `cosim.controller_fmu_loop`.
"""

from __future__ import annotations

import ctypes
import json
import os
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import FailureError
from cosim.fmu_archive import FmuFileError, binary_entry, check_archive, describe, extract, release

if TYPE_CHECKING:
    from cosim.scenario import Scenario

RESOURCE = "resources/controller.json"
EXPORT_KINDS = ("offset-free-eompc", "eompc")
"""The controller kinds `cosim export` writes."""
STATUS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")
STATUS_TEXT = {  # enum eompc_status / eompc_error of eompc.h, as the Python controller names them
    0: "optimal",
    1: "time-optimal",
    2: "fallback: set point outside the output bounds, clipped to them",
    3: "fallback: target outside bounds, least-violation plan",
    4: "fallback: no feasible N <= N_max, least-violation plan",
    5: "fallback: bounds cannot be met, least-overshoot plan at N_max",
    6: "fallback: bounds cannot be met, clipped least-norm plan at N_max",
    -1: "error: a NaN or infinite input, or k_star < 0",
    -2: "error: a NULL argument",
    -3: "error: a QP could not be set up",
}
_INPUTS = ("position_measured", "target", "motion_time")
_REALS = ("current", "disturbance_estimate", "current_target")
_INTEGERS = ("horizon", "k_star", "status", "qps", "iterations")


class ControllerFmuError(FailureError):
    """The controller FMU failed during a run (a bad status)."""


@dataclass(frozen=True)
class ControllerInfo:
    """What a controller FMU is: the controller kind and scenario it was exported from, its sizes."""

    path: Path
    kind: str
    scenario: str
    dt: float
    n_min: int
    n_max: int
    nd: int
    fmi_version: int


def read_info(path: Path) -> ControllerInfo:
    """The facts of the controller FMU `path`, or a one-line FmuFileError when it is not one."""
    path = Path(path)
    md = describe(path)
    if md.coSimulation is None or md.fmiVersion not in ("2.0", "3.0"):
        raise FmuFileError(f"{path.name}: expected an FMI 2.0 or 3.0 co-simulation FMU")
    try:
        with zipfile.ZipFile(path) as archive:
            facts = json.loads(archive.read(RESOURCE))
        return ControllerInfo(
            path,
            str(facts["kind"]),
            str(facts["scenario"]),
            float(facts["dt"]),
            int(facts["n_min"]),
            int(facts["n_max"]),
            int(facts["nd"]),
            int(md.fmiVersion[0]),
        )
    except (KeyError, ValueError, TypeError, OSError, zipfile.BadZipFile) as exc:
        raise FmuFileError(f"{path.name} is not a controller FMU of `cosim export` (its {RESOURCE}: {exc})") from None


def check_sample_time(info: ControllerInfo, dt: float, what: str) -> None:
    """A one-line FmuFileError unless the FMU samples at `dt` (within 1e-12 relative)."""
    if abs(info.dt - dt) > 1e-12 * max(abs(dt), 1e-300):
        raise FmuFileError(
            f"{info.path.name} samples at dt = {info.dt:g} s but {what} samples at dt = {dt:g} s: export the "
            "controller from this scenario"
        )


class ControllerFmu:
    """A controller FMU instance, stepped once per sample. Use as a context manager."""

    def __init__(self, info: ControllerInfo, *, instance_name: str = "controller") -> None:
        self.info = info
        self.path = info.path
        self.md = describe(self.path)
        self.messages: list[str] = []
        self.time = 0.0
        by_name = {v.name: v for v in self.md.modelVariables}
        self._vr = {name: self._resolve(by_name, name) for name in (*_INPUTS, "move_request", *_REALS, *_INTEGERS)}
        self._plan_vrs = self._plan_references(by_name)
        check_archive(self.path, self.md)
        self._unzipdir = tempfile.mkdtemp(prefix="cosim-controller-")
        self._fmu: Any = None
        self._initialised = False
        try:
            self._open(instance_name)
        except BaseException:
            self.close()
            raise

    def _resolve(self, by_name: dict[str, Any], name: str) -> int:
        var = by_name.get(name)
        if var is None:
            raise FmuFileError(
                f"{self.path.name} has no variable {name!r}: it is not a controller FMU of `cosim export`"
            )
        return int(var.valueReference)

    def _plan_references(self, by_name: dict[str, Any]) -> tuple[list[int], list[int]]:
        n = self.info.n_max
        if self.info.fmi_version == 3:
            return [self._resolve(by_name, "plan_current")], [self._resolve(by_name, "plan_position")]
        currents = [self._resolve(by_name, f"plan_current[{i}]") for i in range(n)]
        return currents, [self._resolve(by_name, f"plan_position[{i}]") for i in range(n + 1)]

    # -- set-up ------------------------------------------------------------------------------------

    def _log(self, status: int, category: bytes | str | None, message: bytes | str | None) -> None:
        def text(b: bytes | str | None) -> str:
            return b.decode("utf-8", "replace") if isinstance(b, bytes) else (b or "")

        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.messages.append(f"[{label}] {text(category)}: {text(message)}".replace(": : ", ": "))
        del self.messages[:-50]

    def _open(self, instance_name: str) -> None:
        extract(self.path, self._unzipdir)
        md = self.md
        args = dict(
            guid=md.guid,
            unzipDirectory=self._unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        logger = lambda *a: self._log(a[-3], a[-2], a[-1])  # noqa: E731 - (env, [name,] status, category, message)
        try:
            if self.info.fmi_version == 2:
                from fmpy.fmi2 import FMU2Slave

                self._fmu = FMU2Slave(**args)
            else:
                from fmpy.fmi3 import FMU3Slave

                self._fmu = FMU3Slave(**args)
        except Exception as exc:  # noqa: BLE001 - fmpy and ctypes raise plain Exceptions and OSErrors
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise FmuFileError(f"{self.path.name}: cannot load {binary_entry(md)}: {reason}") from None
        self._instantiate(logger)
        self._bind()

    def _instantiate(self, logger: Callable[..., None]) -> None:
        fmu = self._fmu
        if self.info.fmi_version == 2:
            from fmpy.fmi1 import calloc, free
            from fmpy.fmi2 import (
                fmi2CallbackAllocateMemoryTYPE,
                fmi2CallbackFreeMemoryTYPE,
                fmi2CallbackFunctions,
                fmi2CallbackLoggerTYPE,
            )
            from fmpy.logging import addLoggerProxy

            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(logger)
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(ctypes.byref(callbacks))
            self._callbacks = callbacks  # keep alive as long as the instance
            self._guarded("fmi2Instantiate", lambda: fmu.instantiate(callbacks=callbacks, loggingOn=True))
        else:
            self._guarded("fmi3InstantiateCoSimulation", lambda: fmu.instantiate(loggingOn=True, logMessage=logger))

    def _bind(self) -> None:
        """The hot path: the library's functions without ctypes argument conversion (every argument
        a ctypes object made here; fmpy's wrappers and argtypes cost 0.4-1 us a call) and without
        releasing the GIL (PyDLL: the calls are short and never block)."""
        fmu, v = self._fmu, self.info.fmi_version
        lib = ctypes.PyDLL(os.path.join(self._unzipdir, binary_entry(self.md)))  # the loaded library again
        names = (
            ("SetReal", "SetInteger", "GetReal", "GetInteger")
            if v == 2
            else ("SetFloat64", "SetInt32", "GetFloat64", "GetInt32")
        )
        self._names = tuple(f"fmi{v}{n}" for n in (*names, "DoStep"))
        self._set_real, self._set_int, self._get_real, self._get_int, self._do_step = (
            getattr(lib, name) for name in self._names
        )
        self._c = ctypes.c_void_p(fmu.component)
        self._in_vr = (ctypes.c_uint * 3)(*(self._vr[n] for n in _INPUTS))
        self._in = (ctypes.c_double * 3)()
        self._request_vr = (ctypes.c_uint * 1)(self._vr["move_request"])
        self._request = (ctypes.c_int * 1)()
        self._real_vr = (ctypes.c_uint * 3)(*(self._vr[n] for n in _REALS))
        self.reals = (ctypes.c_double * 3)()
        self._int_vr = (ctypes.c_uint * 5)(*(self._vr[n] for n in _INTEGERS))
        self.ints = (ctypes.c_int * 5)()
        self._t, self._h = ctypes.c_double(), ctypes.c_double()
        self._sizes = {n: ctypes.c_size_t(n) for n in (1, 3, 5)}
        if v == 2:
            self._step_tail: tuple[Any, ...] = (ctypes.c_int(1),)
        else:
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last = ctypes.c_double()
            self._step_tail = (ctypes.c_bool(True), *(ctypes.byref(f) for f in self._flags), ctypes.byref(self._last))

    def _counts(self, n: int) -> tuple[Any, ...]:
        """The count arguments of a get or set of n scalars: nvr, and nValues too in FMI 3.0."""
        size = self._sizes[n]
        return (size,) if self.info.fmi_version == 2 else (size, size)

    def _guarded(self, name: str, fn: Callable[[], Any]) -> Any:
        from fmpy.fmi1 import FMICallException

        try:
            return fn()
        except FMICallException as exc:
            self._fail(name, exc.status)
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions (instantiate returned NULL)
            last = f": {self.messages[-1]}" if self.messages else ""
            raise ControllerFmuError(f"controller FMU {self.path.name}: {name} failed: {exc}{last}") from None

    def _fail(self, name: str, status: int) -> None:
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        last = f": {self.messages[-1]}" if self.messages else ""
        raise ControllerFmuError(
            f"controller FMU {self.path.name}: {name} returned {label} at t = {self.time:g} s{last}"
        )

    def _check(self, status: int, index: int) -> None:
        if status > 1:  # worse than a warning
            self._fail(self._names[index], status)

    # -- the run -----------------------------------------------------------------------------------

    def start(self, y0: float, target: float, motion_time: float, request: int, start_time: float = 0.0) -> None:
        """Initialise at `start_time` with the first sample's inputs: the FMU computes that sample."""
        fmu, v = self._fmu, self.info.fmi_version
        self.time = start_time
        if v == 2:
            self._guarded("fmi2SetupExperiment", lambda: fmu.setupExperiment(startTime=start_time))
            self._guarded("fmi2EnterInitializationMode", fmu.enterInitializationMode)
        else:
            self._guarded("fmi3EnterInitializationMode", lambda: fmu.enterInitializationMode(startTime=start_time))
        self._initialised = True
        self.set_inputs(y0, target, motion_time, request)
        self._guarded(f"fmi{v}ExitInitializationMode", fmu.exitInitializationMode)

    def set_inputs(self, y: float, target: float, motion_time: float, request: int) -> None:
        self._in[0], self._in[1], self._in[2] = y, target, motion_time
        self._request[0] = request
        n3, n1 = self._counts(3), self._counts(1)
        self._check(self._set_real(self._c, self._in_vr, n3[0], self._in, *n3[1:]), 0)
        self._check(self._set_int(self._c, self._request_vr, n1[0], self._request, *n1[1:]), 1)

    def plan(self) -> tuple[np.ndarray, np.ndarray]:
        """The plan of the last sample: currents (N_max) and positions (N_max + 1)."""
        n = self.info.n_max
        out = []
        for vrs, size in zip(self._plan_vrs, (n, n + 1), strict=True):
            refs, values = (ctypes.c_uint * len(vrs))(*vrs), (ctypes.c_double * size)()
            extra = () if self.info.fmi_version == 2 else (ctypes.c_size_t(size),)
            self._check(self._get_real(self._c, refs, ctypes.c_size_t(len(vrs)), values, *extra), 2)
            out.append(np.array(values[:], dtype=np.float64))
        return out[0], out[1]

    def stepper(self, dt: float) -> Callable[[float, float, int, float, float], None]:
        """The per-sample call: `step(t, y, request, target, motion_time)` sets y (and the request's
        inputs when `request` changed), steps [t, t + dt) and reads the outputs into `reals`
        (current, d-hat, u_ref) and `ints` (N, K*, status, QPs, iterations)."""
        c, tail = self._c, self._step_tail
        set_real, set_int, get_real, get_int, do_step = (
            self._set_real,
            self._set_int,
            self._get_real,
            self._get_int,
            self._do_step,
        )
        in_vr, values, request_vr, request = self._in_vr, self._in, self._request_vr, self._request
        real_vr, reals, int_vr, ints = self._real_vr, self.reals, self._int_vr, self.ints
        check, t_now, h = self._check, self._t, self._h
        h.value = dt
        n1, n3, n5 = self._counts(1), self._counts(3), self._counts(5)

        def step(t: float, y: float, new_request: int, target: float, motion_time: float) -> None:
            self.time = t_now.value = t
            values[0] = y
            if new_request != request[0]:
                values[1], values[2], request[0] = target, motion_time, new_request
                check(set_real(c, in_vr, *n3[:1], values, *n3[1:]), 0)
                check(set_int(c, request_vr, *n1[:1], request, *n1[1:]), 1)
            else:
                check(set_real(c, in_vr, *n1[:1], values, *n1[1:]), 0)
            check(do_step(c, t_now, h, *tail), 4)
            check(get_real(c, real_vr, *n3[:1], reals, *n3[1:]), 2)
            check(get_int(c, int_vr, *n5[:1], ints, *n5[1:]), 3)

        return step

    # -- tear-down ---------------------------------------------------------------------------------

    def close(self) -> None:
        """Terminate and free the instance and remove the extracted folder; safe to call twice."""
        fmu, self._fmu = self._fmu, None
        release(fmu, self._initialised, self._unzipdir)

    def __enter__(self) -> ControllerFmu:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def prepare(scenario: Scenario, kind: str | None, path: Path) -> ControllerInfo:
    """The controller FMU `path` for a run of `scenario`, checked against it: the kind (when
    `kind` is given), the sample time and N_min must be the scenario's."""
    info = read_info(path)
    if kind is not None and kind != info.kind:
        raise FmuFileError(f"--controller {kind}: {info.path.name} is the {info.kind} controller (omit --controller)")
    if info.kind not in EXPORT_KINDS:
        raise FmuFileError(
            f"{info.path.name}: controller kind {info.kind!r}, expected one of {', '.join(EXPORT_KINDS)}"
        )
    spec = scenario.controller_for(info.kind)
    check_sample_time(info, spec.model.lti().dt, f"scenario {scenario.name}")
    if spec.settings.n_min != info.n_min:
        raise FmuFileError(
            f"{info.path.name} was exported with N_min = {info.n_min} but scenario {scenario.name} has "
            f"controller.n_min = {spec.settings.n_min}: export the controller from this scenario"
        )
    return info
