"""Run an exported system (`cosim.export.ssp`) in libcosim, the Open Simulation Platform's master,
through libcosimpy: the second master, outside this project's loop.

libcosim loads the .ssp archive itself (the SSD's components, connections, parameter values and its
fixed-step algorithm); the moves and the measurement noise come from the archive's libcosim scenario
file, applied by its scenario manager. libcosim's fixed-step algorithm is Jacobi: every FMU steps over [t_k, t_k+1] with
the inputs transferred at t_k, then the outputs are transferred (read from its
src/cosim/algorithm/fixed_step_algorithm.cpp: a connection is transferred when the step counter is a
multiple of the lowest common multiple of both ends' decimation factors, so no choice of step sizes
or decimation lets the plant see u_k before it steps from t_k). The controller FMU computes u_k from
y_k at the start of its step [t_k, t_k+1]; the plant applies it over [t_k+1, t_k+2]: one sample of
actuation delay, u_0 (computed in initialization) acting over the first two samples.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np
from numpy.typing import NDArray

from cosim.errors import CosimError, FailureError, InputError
from cosim.export.ssp import CONTROLLER, NS, PLANT, SCENARIO_ENTRY, SSD_ENTRY

__all__ = ["LibcosimError", "LibcosimMissing", "LibcosimRun", "run_ssp"]

LIBCOSIMPY = "libcosimpy==0.0.6"
LOG_LEVELS = ("TRACE", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL")  # libcosimpy's CosimLogLevel
_REAL_OUTPUTS = ("current",)
_INTEGER_OUTPUTS = ("horizon", "k_star", "status")


class LibcosimMissing(CosimError, ImportError):
    """libcosimpy is not installed."""


class LibcosimError(FailureError):
    """libcosim refused the system or failed while running it (names the call and libcosim's message)."""


@dataclass(frozen=True)
class LibcosimRun:
    """Per sample k (t_k = k dt, k = 0 .. steps-1) of a libcosim run of the exported system."""

    t: NDArray[np.float64]
    position: NDArray[np.float64]  # the plant's position y_k (what the controller measured at t_k)
    current: NDArray[np.float64]  # u_k, the controller's current computed from y_k
    applied_current: NDArray[np.float64]  # the plant's input over [t_k, t_k+1] (u_k-1; u_0 at k = 0)
    horizon: NDArray[np.int64]  # N, K* and the status the controller chose at sample k
    k_star: NDArray[np.int64]
    status: NDArray[np.int64]
    dt: float


def _libcosimpy() -> Any:
    try:
        import libcosimpy.CosimExecution as execution
    except ImportError:
        raise LibcosimMissing(f"libcosimpy is not installed: expected `pip install {LIBCOSIMPY}`") from None
    return execution


@dataclass(frozen=True)
class _Experiment:
    dt_ns: int
    steps: int
    plant_input: str  # the plant's connectors, as the SSD connects them
    plant_position: str


def _experiment(ssp: Path) -> _Experiment:
    """The base step, the number of samples and the plant's connected variables the SSD of `ssp` gives."""
    try:
        with zipfile.ZipFile(ssp) as z:
            root = ET.fromstring(z.read(SSD_ENTRY))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError) as exc:
        raise InputError(f"{str(ssp)!r}: not an exported system ({exc}); expected an .ssp from write_ssp") from None
    experiment = root.find("ssd:DefaultExperiment", NS)
    fixed = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    if experiment is None or fixed is None or "stopTime" not in experiment.attrib:
        raise InputError(f"{str(ssp)!r}: the SSD has no stop time or fixed-step algorithm, expected both")
    ends = {
        (c.attrib["startElement"], c.attrib["endElement"]): c.attrib
        for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS)
    }
    if (PLANT, CONTROLLER) not in ends or (CONTROLLER, PLANT) not in ends:
        raise InputError(
            f"{str(ssp)!r}: the SSD does not connect {PLANT!r} and {CONTROLLER!r} both ways, expected it to"
        )
    dt_ns = int(round(float(fixed.attrib["baseStepSize"]) * 1e9))
    stop_ns = int(round(float(experiment.attrib["stopTime"]) * 1e9))
    return _Experiment(
        dt_ns,
        stop_ns // dt_ns,
        plant_input=ends[(CONTROLLER, PLANT)]["endConnector"],
        plant_position=ends[(PLANT, CONTROLLER)]["startConnector"],
    )


def run_ssp(ssp: Path, *, isolated: bool = True, log_level: str = "ERROR") -> LibcosimRun:
    """Run the exported system `ssp` in libcosim from t = 0 to its stop time, its moves and noise applied by
    libcosim's scenario manager; the plant's and controller's values per sample. `isolated`: in a
    child process (libcosim 0.11 ends its process with std::terminate when an FMU fails during
    initialization); its failure is a LibcosimError naming libcosim's message."""
    _libcosimpy()
    if log_level not in LOG_LEVELS:
        raise InputError(f"log_level = {log_level!r}: expected one of {', '.join(LOG_LEVELS)}")
    ssp = Path(ssp)
    exp = _experiment(ssp)
    if not isolated:
        return _run_here(ssp, exp, log_level)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.npz"
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])  # this cosim package first, in the child too
        env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
        cmd = [sys.executable, "-m", "cosim.export.libcosim_run", str(ssp), str(out), log_level]
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        if proc.returncode != 0 or not out.exists():
            raise LibcosimError(f"libcosim failed running {ssp.name}: {_reason(proc.stderr, proc.returncode)}")
        with np.load(out) as saved:
            arrays = {name: saved[name] for name in saved.files}
    return LibcosimRun(**{name: value for name, value in arrays.items() if name != "dt"}, dt=float(arrays["dt"]))


def _reason(stderr: str, code: int) -> str:
    """libcosim's message in a child's stderr: the exception that terminated it, else our one line."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    for line in lines:
        if line.startswith("what():"):
            return line.removeprefix("what():").strip()
    for line in reversed(lines):
        if line.startswith(_CHILD_ERROR):
            return line.removeprefix(_CHILD_ERROR)
    return lines[-1] if lines else f"exit code {code}"


_CHILD_ERROR = "libcosim_run error: "


def _run_here(ssp: Path, exp: _Experiment, log_level: str) -> LibcosimRun:
    execution = _libcosimpy()
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(getattr(CosimLogLevel, log_level))
    ex = _call("loading the system", lambda: execution.CosimExecution.from_ssp_file(str(ssp)))
    with tempfile.TemporaryDirectory() as tmp:
        inputs = Path(tmp) / "scenario.json"
        with zipfile.ZipFile(ssp) as z:
            inputs.write_bytes(z.read(SCENARIO_ENTRY))
        return _simulate(ex, inputs, exp)


def main(argv: list[str]) -> int:
    """The child of an isolated run: `python -m cosim.export.libcosim_run SSP OUT.npz LOG_LEVEL`."""
    ssp, out, log_level = Path(argv[0]), Path(argv[1]), argv[2]
    try:
        run = _run_here(ssp, _experiment(ssp), log_level)
    except CosimError as exc:
        print(f"{_CHILD_ERROR}{exc}", file=sys.stderr)
        return 1
    np.savez(out, **{f.name: getattr(run, f.name) for f in fields(run)})
    return 0


def _simulate(ex: Any, inputs: Path, exp: _Experiment) -> LibcosimRun:
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    observer = CosimObserver.create_time_series()
    ex.add_observer(observer)
    series = _series(ex, exp)
    for index, ref, kind in series.values():
        observer.start_time_series(index, ref, kind)
    manager = CosimManipulator.create_scenario_manager()
    ex.add_manipulator(manager)
    if not ex.load_scenario(manager, str(inputs)):
        raise LibcosimError(f"libcosim could not load the scenario {SCENARIO_ENTRY}: {_last_error()}")
    if not ex.simulate_until(exp.steps * exp.dt_ns):
        raise LibcosimError(f"libcosim failed at t = {ex.status().current_time * 1e-9:g} s: {_last_error()}")
    n = exp.steps
    first = {name: 0 if name == "position" else 1 for name in series}  # outputs after the step from t_k
    values = {name: _samples(observer, *spec, first[name], n) for name, spec in series.items()}
    return LibcosimRun(
        t=np.arange(n, dtype=np.float64) * (exp.dt_ns * 1e-9),
        position=np.asarray(values["position"], dtype=float),
        current=np.asarray(values["current"], dtype=float),
        applied_current=np.asarray(values["applied_current"], dtype=float),  # an input: seen after its step
        horizon=np.asarray(values["horizon"], dtype=np.int64),
        k_star=np.asarray(values["k_star"], dtype=np.int64),
        status=np.asarray(values["status"], dtype=np.int64),
        dt=exp.dt_ns * 1e-9,
    )


def _series(ex: Any, exp: _Experiment) -> dict[str, tuple[int, int, Any]]:
    """What is observed: (slave index, value reference, type) by the name of LibcosimRun's field."""
    from libcosimpy.CosimEnums import CosimVariableType

    real, integer = CosimVariableType.REAL, CosimVariableType.INTEGER
    wanted = {"position": (PLANT, exp.plant_position, real), "applied_current": (PLANT, exp.plant_input, real)}
    wanted |= {name: (CONTROLLER, name, real) for name in _REAL_OUTPUTS}
    wanted |= {name: (CONTROLLER, name, integer) for name in _INTEGER_OUTPUTS}
    indices = {name: ex.slave_index_from_instance_name(name) for name in (PLANT, CONTROLLER)}
    refs = {(name, v.name.decode()): v.reference for name, index in indices.items() for v in ex.slave_variables(index)}
    series = {}
    for field, (slave, variable, kind) in wanted.items():
        if (slave, variable) not in refs:
            raise LibcosimError(f"libcosim sees no variable {variable!r} in {slave!r}: expected the FMU to have it")
        series[field] = (indices[slave], refs[(slave, variable)], kind)
    return series


def _samples(observer: Any, index: int, ref: int, kind: Any, first: int, count: int) -> list[Any]:
    """The values of steps first .. first+count-1 (step 0: after initialization) of one observed
    variable. libcosimpy 0.0.6 trims its answer by the number of step numbers 0 in it (unfilled
    entries and step 0 alike), and its sample_count is a range of steps: one step more is asked for,
    and the steps returned are checked."""
    from libcosimpy.CosimEnums import CosimVariableType

    read = observer.time_series_real_samples if kind == CosimVariableType.REAL else observer.time_series_integer_samples
    _, steps, values = read(index, ref, first, count + 1)
    if list(steps[:count]) != list(range(first, first + count)):
        got = f"{len(steps)} samples from step {steps[0] if steps else None}"
        raise LibcosimError(f"libcosim's time series of value reference {ref}: {got}, expected {count} from {first}")
    return list(values[:count])


def _call(what: str, fn: Any) -> Any:
    try:
        return fn()
    except AssertionError:  # libcosimpy reports libcosim's failures as assertions
        raise LibcosimError(f"libcosim failed {what}: {_last_error()}") from None


def _last_error() -> str:
    from libcosimpy._internal import get_last_error_message

    return str(get_last_error_message()) or "no message"


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
