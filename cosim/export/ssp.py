"""The exported system: the plant FMU and the controller FMU connected, as an SSP 1.0 archive.

`write_ssp` writes one ``.ssp`` file (a zip) that a second master runs without this project:

- ``SystemStructure.ssd``: the two components, their connections (plant position -> controller
  ``position_measured``, controller ``current`` -> plant input), the scenario's plant parameters and
  the controller's ``sample_offset`` as parameter values, the default experiment (start 0, stop =
  the scenario's duration) and, in the Open Simulation Platform's annotations that libcosim reads, a
  fixed-step algorithm with the sample time as base step and as both components' step size hint;
- ``resources/plant.fmu`` and ``resources/controller.fmu``;
- ``resources/scenario.json``: what SSP has no schema for, as a libcosim scenario file: the
  scenario's moves (at each sample a move is taken, ``target``, ``motion_time`` (K* dt) and
  ``move_request`` (1, 2, ...) are overridden together, half a sample before that sample, so that
  they are set before the controller's step that starts there; a move at t = 0 is given as start
  values of those inputs in the SSD instead, since the controller computes sample 0 in
  initialization) and its measurement noise n_k (`cosim run`'s sequence: n_0 is the offset of a
  linear transformation on the measurement's connection, present in initialization, and from
  sample k >= 1 on a bias n_k - n_0 on ``position_measured``, so the controller measures
  (y_k + n_0) + (n_k - n_0): `cosim run`'s y_k + n_k to a rounding at the ulp of y, ~1e-17 m).

Timing: libcosim's fixed-step algorithm is Jacobi (both FMUs step over the same interval, then the
outputs are transferred), so the controller computes u_k from y_k at the start of its step
[t_k, t_k+1] and the plant receives u_k at t_k+1: one sample of actuation delay (u_0 acts over the
first two samples), which `cosim run`'s Gauss-Seidel loop does not have. No libcosim algorithm
closes a loop without that delay (see `cosim.export.libcosim_run`).

FMI 2.0 Enumeration variables are not supported by libcosim (it ignores them, and so ignores a
parameter value given to one): the packaged plant FMU's model description declares each Enumeration
parameter as an Integer with the same value reference and start value (FMI 2.0 sets both with
fmi2SetInteger; the binary is unchanged), and the SSD gives the scenario's item by its value.
"""

from __future__ import annotations

import json
import math
import re
import tempfile
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any
from xml.etree import ElementTree as ET

import numpy as np
from numpy.typing import NDArray

from cosim.errors import InputError
from cosim.fmu_archive import describe

if TYPE_CHECKING:  # controller is imported where it is used: the libcosim child process needs none of it
    import controller as ctl
    from cosim.scenario import Scenario

__all__ = [
    "CONTROLLER",
    "CONTROLLER_INPUTS",
    "PLANT",
    "SCENARIO_ENTRY",
    "SSD_ENTRY",
    "MoveEvent",
    "SspError",
    "move_events",
    "write_ssp",
]

SSD_ENTRY = "SystemStructure.ssd"
PLANT = "plant"
CONTROLLER = "controller"
PLANT_ENTRY = "resources/plant.fmu"
CONTROLLER_ENTRY = "resources/controller.fmu"
SCENARIO_ENTRY = "resources/scenario.json"
CONTROLLER_RESOURCE = "resources/controller.json"  # in the controller FMU: the kind it was exported for

# The controller FMU's variables this system uses, with their SSP connector types.
CONTROLLER_INPUTS = {"position_measured": "Real", "target": "Real", "motion_time": "Real", "move_request": "Integer"}
CONTROLLER_OUTPUT = "current"

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
OSP_ANNOTATION = "com.opensimulationplatform"
SSV_TYPES = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String", "Enumeration": "Integer"}
NANOSECOND = 1e-9  # libcosim's unit of time: every time it is given must be a whole number of them


class SspError(InputError):
    """The FMUs or the scenario cannot be written as the system (names the part and what was expected)."""


@dataclass(frozen=True, slots=True)
class MoveEvent:
    """A move the controller FMU takes at sample `k`: its inputs' values then."""

    k: int
    target: float
    motion_time: float  # K* dt [s]
    request: int  # move_request: 1 for the first move, then one more per move


def move_events(moves: Sequence[ctl.Move], dt: float, steps: int) -> list[MoveEvent]:
    """The samples at which the reference of `controller.reference_at` takes a new move, with the
    controller FMU's inputs for it (K* as motion_time = K* dt). A move that `reference_at` continues
    (same target, K* one less, not below 0) is no event; before the first move there is none."""
    import controller as ctl

    events: list[MoveEvent] = []
    previous: tuple[float, int] | None = None
    for k in range(steps):
        ref = ctl.reference_at(moves, k * dt, dt, [math.nan])
        target, k_star = float(ref.y_ref[0]), int(ref.k_star)
        now = None if math.isnan(target) else (target, k_star)
        continued = None if previous is None else (previous[0], max(0, previous[1] - 1))
        if now is not None and now != continued:
            events.append(MoveEvent(k, target, k_star * dt, len(events) + 1))
        previous = now
    return events


def write_ssp(
    plant_fmu: Path,
    controller_fmu: Path,
    scenario: Scenario,
    out: Path,
    *,
    kind: str | None = None,
) -> Path:
    """Write the system of `scenario` (its plant FMU `plant_fmu`, the controller FMU exported from
    it for `kind`) to the SSP archive `out` (.ssp); return `out`. The scenario's measurement noise
    (the sequence `cosim run` adds) is in the system too: n_0 as the offset of the measurement's
    connection (a linear transformation, there in initialization), n_k - n_0 as a libcosim bias on
    position_measured from sample k on."""
    import controller as ctl

    out = Path(out)
    if out.suffix != ".ssp":
        raise SspError(f"out = {str(out)!r}: expected a file name ending in .ssp")
    if scenario.settle_before:
        raise SspError(
            f"settle_before = {scenario.settle_before:g} s: the exported system starts both FMUs at t = 0, "
            "without the servo hold before it; expected settle_before = 0 (--set settle_before=0)"
        )
    dt = scenario.controller_for(kind).model.lti().dt
    steps = int(round(scenario.duration / dt))
    _check_time(dt, "the sample time dt")
    plant_md, controller_md = describe(Path(plant_fmu)), describe(Path(controller_fmu))
    plant_vars = _variables(plant_md, "plant FMU")
    controller_vars = _variables(controller_md, "controller FMU")
    v = scenario.plant.variables
    _require(plant_vars, "plant FMU", {v.input: ("input", ("Real",)), v.position: ("output", ("Real",))})
    _require(controller_vars, "controller FMU", _controller_roles())
    _check_controller_dt(controller_vars, dt)
    _check_controller_kind(Path(controller_fmu), scenario.controller_for(kind).kind)
    events = move_events(tuple(ctl.Move(m.time, m.target, m.motion_time) for m in scenario.moves), dt, steps)
    noise = measurement_noise(scenario, steps)
    system = _System(
        name=scenario.name,
        dt=dt,
        stop=steps * dt,
        plant_input=v.input,
        plant_position=v.position,
        plant_parameters=_parameters(plant_vars, dict(scenario.plant.parameters), "plant.parameters"),
        controller_parameters=_controller_start(controller_vars, events),
        noise_offset=float(noise[0]) if noise.size else 0.0,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        partial = Path(tmp) / out.name
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(SSD_ENTRY, ssd_text(system))
            z.writestr(PLANT_ENTRY, _plant_archive(Path(plant_fmu), plant_md))
            z.write(controller_fmu, CONTROLLER_ENTRY)
            z.writestr(SCENARIO_ENTRY, scenario_json(events, noise, dt, steps * dt))
        partial.replace(out)
    return out


@dataclass(frozen=True)
class _System:
    name: str
    dt: float
    stop: float
    plant_input: str
    plant_position: str
    plant_parameters: list[tuple[str, str, Any]]  # name, SSV type, value
    controller_parameters: list[tuple[str, str, Any]]
    noise_offset: float  # n_0 [m]: the offset of the measurement's connection


def _check_time(value: float, what: str) -> None:
    ticks = value / NANOSECOND
    if value <= 0.0 or abs(ticks - round(ticks)) > 1e-6:
        raise SspError(f"{what} = {value!r} s: expected a positive whole number of nanoseconds (libcosim's time unit)")


def _variables(md: Any, what: str) -> dict[str, Any]:
    if md.fmiVersion != "2.0":
        raise SspError(f"{what} is FMI {md.fmiVersion}: expected FMI 2.0 (libcosim reads FMI 1.0 and 2.0 only)")
    if md.coSimulation is None:
        raise SspError(f"{what} has no co-simulation interface: expected a co-simulation FMU")
    return {var.name: var for var in md.modelVariables}


def _controller_roles() -> dict[str, tuple[str, tuple[str, ...]]]:
    roles: dict[str, tuple[str, tuple[str, ...]]] = {
        name: ("input", (kind,)) for name, kind in CONTROLLER_INPUTS.items()
    }
    roles[CONTROLLER_OUTPUT] = ("output", ("Real",))
    roles["sample_offset"] = ("parameter", ("Real",))
    return roles


def _require(variables: dict[str, Any], what: str, roles: dict[str, tuple[str, tuple[str, ...]]]) -> None:
    """Each named variable exists with its causality and one of its types."""
    for name, (causality, types) in roles.items():
        var = variables.get(name)
        if var is None:
            raise SspError(f"{what} has no variable {name!r}: expected a {'/'.join(types)} {causality}")
        if var.causality != causality or var.type not in types:
            raise SspError(
                f"{what} variable {name!r} is a {var.type} {var.causality}: expected a {'/'.join(types)} {causality}"
            )


def _check_controller_dt(variables: dict[str, Any], dt: float) -> None:
    """The controller FMU's own sample time, its constant `sample_time` where it declares one."""
    var = variables.get("sample_time")
    if var is not None and var.start is not None and abs(float(var.start) - dt) > 1e-12:
        raise SspError(f"controller FMU dt = {float(var.start)!r} s: expected the scenario's sample time {dt!r} s")


def _check_controller_kind(path: Path, kind: str) -> None:
    """The kind the controller FMU says it runs (`cosim export`'s resources/controller.json), where it says one."""
    with zipfile.ZipFile(path) as z:
        if CONTROLLER_RESOURCE not in z.namelist():
            return
        try:
            said = json.loads(z.read(CONTROLLER_RESOURCE)).get("kind")
        except (ValueError, AttributeError):
            return
    if isinstance(said, str) and said != kind:
        raise SspError(f"controller FMU runs the {said!r} controller: expected the scenario's {kind!r}")


def _parameters(variables: dict[str, Any], values: dict[str, Any], where: str) -> list[tuple[str, str, Any]]:
    """Each (name, SSV type, value) of `values`, checked against the FMU (libcosim only warns of a
    parameter it does not know and runs on without it)."""
    out = []
    for name, value in values.items():
        var = variables.get(name)
        if var is None or var.causality not in ("parameter", "input"):
            raise SspError(f"{where}.{name}: the plant FMU has no parameter {name!r}")
        out.append((name, SSV_TYPES[var.type], _value(var, value, f"{where}.{name}")))
    return out


def _value(var: Any, value: Any, where: str) -> Any:
    if var.type == "Enumeration":
        items = {item.name: int(item.value) for item in var.declaredType.items}
        if isinstance(value, str):
            if value not in items:
                raise SspError(f"{where} = {value!r}: expected one of {', '.join(items)}")
            return items[value]
        return int(value)
    if var.type == "Boolean":
        return bool(value)
    if var.type == "String":
        return str(value)
    number = int(value) if var.type == "Integer" else float(value)
    low = -math.inf if var.min is None else float(var.min)
    high = math.inf if var.max is None else float(var.max)
    if not low <= number <= high:
        raise SspError(f"{where} = {number!r}: expected a value in [{low:g}, {high:g}] (the FMU's min and max)")
    return number


def _controller_start(variables: dict[str, Any], events: list[MoveEvent]) -> list[tuple[str, str, Any]]:
    start: list[tuple[str, str, Any]] = [("sample_offset", "Real", 0.0)]
    first = events[0] if events else None
    if first is not None and first.k == 0:
        start += [("target", "Real", first.target), ("motion_time", "Real", first.motion_time)]
        start.append(("move_request", "Integer", first.request))
    return start


def measurement_noise(scenario: Scenario, steps: int) -> NDArray[np.float64]:
    """The noise `cosim run` adds to the measured position, one value per sample (as cosim.master.prepare)."""
    return np.random.default_rng(scenario.noise.seed).normal(0.0, scenario.noise.std, steps)


def scenario_json(events: Iterable[MoveEvent], noise: NDArray[np.float64], dt: float, stop: float) -> str:
    """The libcosim scenario (JSON) that overrides the controller's move inputs at each event after
    sample 0 and biases its measured position by n_k - n_0 from each sample k >= 1 on (when there is
    noise), half a sample before the sample (its step starts at k dt: whole nanoseconds either way)."""
    entries: list[dict[str, Any]] = []
    moves = {e.k: e for e in events if e.k > 0}  # k = 0: start values in the SSD (computed in initialization)
    for k in range(1, noise.size):
        time = (k - 0.5) * dt
        if noise[0] != 0.0 or noise[k] != 0.0:
            bias = float(noise[k] - noise[0])
            entries.append({"time": time, "variable": "position_measured", "action": "bias", "value": bias})
        e = moves.get(k)
        if e is not None:
            for name, value in (("target", e.target), ("motion_time", e.motion_time), ("move_request", e.request)):
                entries.append({"time": time, "variable": name, "value": value})
    doc = {
        "description": "the controller FMU's move inputs and measurement noise, set before the step of their sample",
        "defaults": {"model": CONTROLLER, "action": "override"},
        "events": entries,
        "end": stop,
    }
    return json.dumps(doc, indent=2) + "\n"


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def ssd_text(system: _System) -> str:
    """The SystemStructure.ssd of `system` (SSP 1.0)."""
    for prefix, uri in NS.items():
        ET.register_namespace(prefix, uri)
    root = ET.Element(_q("ssd", "SystemStructureDescription"), {"name": system.name, "version": "1.0"})
    sys_el = ET.SubElement(root, _q("ssd", "System"), {"name": system.name, "description": _description(system)})
    elements = ET.SubElement(sys_el, _q("ssd", "Elements"))
    plant_connectors = [(system.plant_input, "input", "Real"), (system.plant_position, "output", "Real")]
    _component(elements, PLANT, PLANT_ENTRY, plant_connectors, system.plant_parameters, system.dt)
    controller_connectors = [(name, "input", kind) for name, kind in CONTROLLER_INPUTS.items()]
    controller_connectors.append((CONTROLLER_OUTPUT, "output", "Real"))
    _component(elements, CONTROLLER, CONTROLLER_ENTRY, controller_connectors, system.controller_parameters, system.dt)
    connections = ET.SubElement(sys_el, _q("ssd", "Connections"))
    for start, start_connector, end, end_connector in (
        (PLANT, system.plant_position, CONTROLLER, "position_measured"),
        (CONTROLLER, CONTROLLER_OUTPUT, PLANT, system.plant_input),
    ):
        attrs = {"startElement": start, "startConnector": start_connector}
        link = ET.SubElement(
            connections, _q("ssd", "Connection"), attrs | {"endElement": end, "endConnector": end_connector}
        )
        if end_connector == "position_measured" and system.noise_offset != 0.0:
            ET.SubElement(
                link, _q("ssc", "LinearTransformation"), {"factor": "1.0", "offset": repr(system.noise_offset)}
            )
    experiment = ET.SubElement(root, _q("ssd", "DefaultExperiment"), {"startTime": "0", "stopTime": repr(system.stop)})
    algorithm = ET.SubElement(_osp_annotation(experiment), _q("osp", "Algorithm"))
    ET.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), {"baseStepSize": repr(system.dt)})
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def _description(system: _System) -> str:
    return (
        f"The plant and the exported controller of scenario {system.name!r}, sampled every {system.dt:g} s;"
        f" the moves and the measurement noise are in {SCENARIO_ENTRY} (a libcosim scenario)"
    )


def _osp_annotation(parent: ET.Element) -> ET.Element:
    annotations = ET.SubElement(parent, _q("ssd", "Annotations"))
    return ET.SubElement(annotations, _q("ssc", "Annotation"), {"type": OSP_ANNOTATION})


def _component(
    parent: ET.Element,
    name: str,
    source: str,
    connectors: list[tuple[str, str, str]],
    parameters: list[tuple[str, str, Any]],
    dt: float,
) -> None:
    comp = ET.SubElement(parent, _q("ssd", "Component"), {"name": name, "source": source})
    conns = ET.SubElement(comp, _q("ssd", "Connectors"))
    for connector, kind, type_ in connectors:
        ET.SubElement(ET.SubElement(conns, _q("ssd", "Connector"), {"name": connector, "kind": kind}), _q("ssc", type_))
    if parameters:
        binding = ET.SubElement(ET.SubElement(comp, _q("ssd", "ParameterBindings")), _q("ssd", "ParameterBinding"))
        values = ET.SubElement(binding, _q("ssd", "ParameterValues"))
        pset = ET.SubElement(values, _q("ssv", "ParameterSet"), {"version": "1.0", "name": "initialValues"})
        params = ET.SubElement(pset, _q("ssv", "Parameters"))
        for pname, type_, value in parameters:
            param = ET.SubElement(params, _q("ssv", "Parameter"), {"name": pname})
            ET.SubElement(param, _q("ssv", type_), {"value": _text(value)})
    ET.SubElement(_osp_annotation(comp), _q("osp", "StepSizeHint"), {"value": repr(dt)})


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def _plant_archive(path: Path, md: Any) -> bytes:
    """The plant FMU's bytes, its Enumeration parameters declared as Integer (libcosim ignores FMI 2.0
    enumerations); unchanged when it has none."""
    names = [var.name for var in md.modelVariables if var.type == "Enumeration" and var.causality == "parameter"]
    if not names:
        return path.read_bytes()
    with tempfile.SpooledTemporaryFile() as buffer:
        with zipfile.ZipFile(path) as src, zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as dst:
            for info in src.infolist():
                data = src.read(info)
                if info.filename == "modelDescription.xml":
                    data = enumerations_as_integers(data.decode("utf-8"), names).encode("utf-8")
                dst.writestr(info, data)
        buffer.seek(0)
        return buffer.read()


_SCALAR = re.compile(r'(<ScalarVariable\b[^>]*\bname="(?P<name>[^"]+)"[^>]*>)(?P<body>.*?)(</ScalarVariable>)', re.S)
_ENUM = re.compile(r"<Enumeration\b(?P<attrs>[^>]*?)(?P<end>/?>)")
_DECLARED = re.compile(r'\s+declaredType="[^"]*"')


def enumerations_as_integers(text: str, names: Sequence[str]) -> str:
    """An FMI 2.0 model description with the Enumeration variables `names` declared as Integer (the
    same start, min and max; the declaredType dropped), everything else byte for byte."""

    def retype(match: re.Match[str]) -> str:
        if match.group("name") not in names:
            return match.group(0)
        body = _ENUM.sub(
            lambda m: f"<Integer{_DECLARED.sub('', m.group('attrs'))}{m.group('end')}", match.group("body")
        )
        body = body.replace("</Enumeration>", "</Integer>")
        return f"{match.group(1)}{body}{match.group(4)}"

    return _SCALAR.sub(retype, text)
