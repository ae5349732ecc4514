"""The master's loop with a controller FMU in C, for runs without logs (`cosim run --controller-fmu
FILE --no-logs`, with or without --actuation-delay): the same calls on the same values as
`cosim.controller_fmu_loop.loop`, without Python between them.

Both FMUs are opened by the Python side as for the Python loop (fmpy: extract, load, instantiate,
initialise; the controller's first sample computed in initialization mode). Then
`cosim/export/c/loop/cosim_loop.c`, compiled once into the cache next to the FMUs (its name carries
the digest of its source, compiler and flags) and loaded with ctypes, gets the instances, the FMI
functions of the loaded libraries, the value references and the run's arrays, and steps the samples
itself, 5 ms of wall time a call: between calls this module honours a stop signal and reports
progress. A failing call, a non-finite position or a plant asking to terminate ends the C loop with
the failure noted; the error raised is the Python loop's, from the same objects (`fmu.Plant`,
`ControllerFmu`), so the message and the exit code are the same.

With logs, --live or --realtime the Python loop runs (the recorders want Python objects each sample);
also when COSIM_LOOP=python is set (for comparisons) or the C loop cannot be compiled.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.fmu import PlantError
from cosim.signals import RUN_ARRAYS

if TYPE_CHECKING:
    from cosim import fmu as fmu_mod
    from cosim.actuation import ActuationDelay
    from cosim.controller_fmu import ControllerFmu
    from cosim.controller_fmu_loop import Requests
    from cosim.interrupts import StopRequest
    from cosim.master import Prepared, Progress

SOURCE = Path(__file__).resolve().parent / "export" / "c" / "loop" / "cosim_loop.c"
FLAGS = ("-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra")
BUDGET_S = 0.005
"""Wall time of one call of the C loop: how late a stop signal is seen and progress reported, at most."""
_MAX_OUTPUTS = 8  # the plant's outputs the C loop reads at most (it reads position, velocity, disturbance)
_ARRAYS = (
    "t",
    "position_ref",
    "position_measured",
    "position_true",
    "disturbance_acting",
    "disturbance_estimate",
    "horizon",
    "k_star",
    "qps",
    "controller_time_s",
    "current",
    "current_computed",
)  # in the order of the struct's out pointers
assert sorted(_ARRAYS) == sorted(RUN_ARRAYS), "the C loop fills every array of a run, once"
_FIELDS = (
    *("t", "ref", "measured", "true_position", "acting", "estimate"),
    *("horizon", "k_star", "qps", "took", "current", "computed"),
)  # the struct's out pointers, one for each of _ARRAYS


class _Fmu(ctypes.Structure):
    _fields_ = [
        ("instance", ctypes.c_void_p),
        ("fmi_version", ctypes.c_int),
        ("get_real", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("get_int", ctypes.c_void_p),
        ("set_int", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
    ]


class _Loop(ctypes.Structure):
    _fields_ = [
        ("plant", _Fmu),
        ("ctrl", _Fmu),
        ("plant_out_vr", ctypes.c_void_p),
        ("plant_n_out", ctypes.c_size_t),
        ("plant_i_disturbance", ctypes.c_long),
        ("plant_u_vr", ctypes.c_uint),
        ("ctrl_in_vr", ctypes.c_void_p),
        ("ctrl_request_vr", ctypes.c_void_p),
        ("ctrl_real_vr", ctypes.c_void_p),
        ("ctrl_int_vr", ctypes.c_void_p),
        ("no_estimate", ctypes.c_long),
        ("delay", ctypes.c_long),
        ("history", ctypes.c_void_p),
        ("n_history", ctypes.c_long),
        ("dt", ctypes.c_double),
        ("noise", ctypes.c_void_p),
        ("request_index", ctypes.c_void_p),
        ("target", ctypes.c_void_p),
        ("motion_time", ctypes.c_void_p),
        ("position_ref", ctypes.c_void_p),
        *((name, ctypes.c_void_p) for name in _FIELDS),
        ("first_position", ctypes.c_double),
        ("first_disturbance", ctypes.c_double),
        ("plant_time", ctypes.c_double),
        ("request", ctypes.c_int64),
        ("failed_k", ctypes.c_long),
        ("failed_status", ctypes.c_int),
        ("bad_value", ctypes.c_double),
    ]


# loop_run's failures (cosim_loop.c): the plant's hot-path call index (fmu.Plant._names) or the
# controller's (ControllerFmu._names: SetReal, SetInteger, GetReal, GetInteger, DoStep)
_PLANT_CALLS = {1: 0, 2: 1, 3: 2}
_PLANT_NONFINITE, _PLANT_TERMINATE = 4, 5
_CTRL_CALLS = {6: 0, 7: 1, 8: 4, 9: 2, 10: 3}

calls = 0
"""Runs through the C loop in this process (tests and benchmarks check which loop ran)."""
_loaded: list[ctypes.CDLL | None] = []  # library()'s answer, once a process


def wanted(run: Prepared) -> bool:
    """Whether the run goes through the C loop: no logs, no pacing, and COSIM_LOOP is not "python"."""
    return run.stem is None and run.realtime is None and os.environ.get("COSIM_LOOP", "c") != "python"


def fits(run: Prepared, plant: fmu_mod.Plant) -> bool:
    """Whether the C loop can take the run's arrays (float64, one value a sample, contiguous: what
    the master allocates) and the plant's outputs (position, velocity, disturbance: three at most)."""
    steps = run.noise.size
    arrays = (run.arrays[name] for name in _ARRAYS)
    return len(plant._out_vrs) <= _MAX_OUTPUTS and all(
        a.dtype == np.float64 and a.flags.c_contiguous and a.size == steps for a in arrays
    )


def library() -> ctypes.CDLL | None:
    """The compiled C loop, loaded (compiled into the cache first when it is not there); None when it
    cannot be compiled (no compiler): the Python loop runs then. Once a process: the master calls
    it before the loop's clock starts."""
    if not _loaded:
        _loaded.append(_load())
    return _loaded[0]


def _load() -> ctypes.CDLL | None:
    from models.build import default_fmu_dir, find_compiler
    from models.errors import BuildError

    try:
        compiler = find_compiler()
    except BuildError:
        return None
    source = SOURCE.read_bytes()
    digest = hashlib.sha256(b"\0".join([*(c.encode() for c in (*compiler, *FLAGS)), source])).hexdigest()[:16]
    path = default_fmu_dir() / "loop" / f"cosim_loop-{digest}.so"
    if not path.is_file() and not _compile(compiler, path):
        return None
    lib = ctypes.CDLL(str(path))
    lib.loop_run.argtypes = [ctypes.POINTER(_Loop), ctypes.c_long, ctypes.c_long, ctypes.c_double, ctypes.c_void_p]
    lib.loop_run.restype = ctypes.c_int
    return lib


def _compile(compiler: list[str], path: Path) -> bool:
    """Compile the C loop into `path` (atomically: a partial file renamed); False when it fails."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    command = [*compiler, *FLAGS, "-shared", "-o", str(partial), str(SOURCE), "-lm"]
    try:
        done = subprocess.run(command, capture_output=True, text=True, check=False, timeout=120)
        if done.returncode != 0:
            return False
        os.replace(partial, path)
        return True
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        partial.unlink(missing_ok=True)


def _address(fn: Any) -> int:
    return int(ctypes.cast(fn, ctypes.c_void_p).value or 0)


def _pointer(array: np.ndarray) -> int:
    return int(array.ctypes.data)


class _Run:
    """The struct the C loop reads and writes, and every buffer it points to (kept alive here)."""

    def __init__(self, run: Prepared, plant: fmu_mod.Plant, ctrl: ControllerFmu, req: Requests, y0: float) -> None:
        arrays = run.arrays  # as `fits` checked them
        self.steps = int(run.noise.size)
        self.inputs = [
            np.ascontiguousarray(run.noise, dtype=np.float64),
            np.ascontiguousarray(req.index, dtype=np.int64),
            np.ascontiguousarray(req.target, dtype=np.float64),
            np.ascontiguousarray(req.motion_time, dtype=np.float64),
            np.ascontiguousarray(np.where(req.index > 0, req.target, y0), dtype=np.float64),
        ]
        self.plant_out_vr = (ctypes.c_uint * len(plant._out_vrs))(*plant._out_vrs)
        s = self.struct = _Loop()
        s.plant, s.ctrl = _plant_fmu(plant), _controller_fmu(ctrl)
        s.plant_out_vr, s.plant_n_out = ctypes.addressof(self.plant_out_vr), len(plant._out_vrs)
        s.plant_i_disturbance = -1 if plant._index_disturbance is None else plant._index_disturbance
        s.plant_u_vr = plant._vr_u
        s.ctrl_in_vr, s.ctrl_request_vr = ctypes.addressof(ctrl._in_vr), ctypes.addressof(ctrl._request_vr)
        s.ctrl_real_vr, s.ctrl_int_vr = ctypes.addressof(ctrl._real_vr), ctypes.addressof(ctrl._int_vr)
        s.no_estimate, s.delay, s.dt = int(ctrl.info.nd == 0), run.actuation_delay, ctrl.info.dt
        s.noise, s.request_index, s.target, s.motion_time, s.position_ref = (_pointer(a) for a in self.inputs)
        for field, name in zip(_FIELDS, _ARRAYS, strict=True):
            setattr(s, field, _pointer(arrays[name]))

    def in_flight(self, delay: ActuationDelay) -> None:
        """The currents the actuation delay holds already (the hold's last ones; none without a hold)."""
        self.history = np.array(list(delay._queue), dtype=np.float64)
        self.struct.history, self.struct.n_history = _pointer(self.history), self.history.size


def _plant_fmu(plant: fmu_mod.Plant) -> _Fmu:
    lib = plant._fmu.dll  # fmpy's handle of the plant's library
    v = plant.fmi_version
    get, put, step = ("GetReal", "SetReal", "DoStep") if v == 2 else ("GetFloat64", "SetFloat64", "DoStep")
    f = _Fmu(instance=plant._fmu.component, fmi_version=v)
    f.get_real, f.set_real, f.do_step = (_address(getattr(lib, f"fmi{v}{name}")) for name in (get, put, step))
    return f


def _controller_fmu(ctrl: ControllerFmu) -> _Fmu:
    f = _Fmu(instance=ctrl._c.value, fmi_version=ctrl.info.fmi_version)
    f.set_real, f.set_int, f.get_real, f.get_int, f.do_step = (
        _address(fn) for fn in (ctrl._set_real, ctrl._set_int, ctrl._get_real, ctrl._get_int, ctrl._do_step)
    )
    return f


Start = tuple["Requests", "fmu_mod.Outputs", float, "ActuationDelay"]
"""Where the C loop starts: the move requests, the plant's outputs read before the first sample, the
measured position the run starts from (y0: the reference before the first move) and the actuation
delay as the hold before t = 0 left it (the currents in flight)."""


def prepare(run: Prepared, plant: fmu_mod.Plant, ctrl: ControllerFmu, start: Start) -> _Run:
    """What the C loop reads and writes for the run's samples, set up before the loop's clock starts
    (building it is not stepping)."""
    req, first, y0, delay = start
    state = _Run(run, plant, ctrl, req, y0)
    state.struct.first_position, state.struct.first_disturbance = first.position, first.disturbance
    state.in_flight(delay)
    return state


def loop(
    lib: ctypes.CDLL,
    state: _Run,
    plant: fmu_mod.Plant,
    ctrl: ControllerFmu,
    progress: Progress | None,
    stop: StopRequest,
) -> None:
    """The run's samples through the C loop `lib` (`library()`) on `state` (`prepare`), the controller
    FMU started already (`ControllerFmu.start`, or the hold before t = 0)."""
    global calls
    calls += 1
    s = state.struct
    steps = state.steps
    s.plant_time, s.request = plant.time, int(ctrl._request[0])  # the request the FMU has
    k, done = 0, ctypes.c_long()
    while k < steps:
        if stop.requested:
            raise KeyboardInterrupt
        failed = lib.loop_run(ctypes.byref(s), k, steps, BUDGET_S, ctypes.byref(done))
        plant.time, k = s.plant_time, done.value
        if failed:
            _raise(failed, s, plant, ctrl)
        if progress is not None:
            progress(k, steps)


def _raise(failed: int, s: _Loop, plant: fmu_mod.Plant, ctrl: ControllerFmu) -> None:
    """The error of the Python loop at the failure the C loop noted."""
    if failed in _PLANT_CALLS:
        plant._failed(_PLANT_CALLS[failed], s.failed_status)
    if failed == _PLANT_NONFINITE:
        value = float(s.bad_value)
        raise PlantError(f"{plant.path.name}: output {plant.mapping.position!r} is {value} at t = {plant.time:g} s")
    if failed == _PLANT_TERMINATE:
        end = plant.time + s.dt
        raise PlantError(f"{plant.path.name} asked to terminate the simulation at t = {end:g} s")
    if failed in _CTRL_CALLS:
        ctrl.time = s.failed_k * s.dt
        ctrl._check(s.failed_status, _CTRL_CALLS[failed])
    raise RuntimeError(f"the C loop failed with code {failed} at sample {s.failed_k}")
