"""The exported controller step as a co-simulation FMU (FMI 2.0 or 3.0), built from source.

From the C sources that `cosim.export.generate.export_c` wrote (a `CExport`), this stages the FMU's
``sources/`` folder (the export as it is, the plants' FMI glue of ``models/src/`` with
``c/fmu/controller_instance.c``, the controller's implementation of its ``instance.h``, and the FMI
headers), writes the model description for the export's sizes, compiles the shared library with
`models.build` and zips the archive atomically. Only single-input single-output controllers (m = p = 1)
are built.

Example::

    from cosim.export.generate import export_c
    from cosim.export.fmu import build_controller_fmu
    export = export_c(scenario, "offset-free-eompc", Path("out/c"))
    build_controller_fmu(export, 3, Path("out/paper_offset-free-eompc_fmi3.fmu"))

The variables (value references fixed here and in ``c/fmu/controller_instance.c``):
inputs ``position_measured`` [m], ``target`` [m], ``motion_time`` [s] and ``move_request`` (Integer,
each change a new request: target and motion_time are taken at that sample); the parameter
``sample_offset`` [s]; outputs ``current`` [A], ``disturbance_estimate`` [A] (0 for EOMPC),
``current_target`` [A], ``horizon``, ``k_star``, ``status`` (enum eompc_status, < 0 an error),
``qps``, ``iterations``, the plan ``plan_current`` (N_max values) and ``plan_position`` (N_max + 1):
arrays in FMI 3.0, scalars ``plan_current[0]``... in FMI 2.0 (which has no arrays); constants
``sample_time`` [s], ``horizon_min``, ``horizon_max``.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

from cosim.export.binding import CFLAGS, daqp_objects
from models import build
from models.errors import BuildError

if TYPE_CHECKING:
    from cosim.export.generate import CExport

MODEL_IDENTIFIER = "eompc_controller"
GLUE_DIR = Path(__file__).resolve().parent / "c" / "fmu"
_INSTANCE = "controller_instance.c"  # the controller's models/src/instance.h, under the plants' glue
PLAN_CURRENT_VR0 = 100_000  # FMI 2.0: plan_current[i] has value reference PLAN_CURRENT_VR0 + i
PLAN_POSITION_VR0 = 200_000
RESOURCE = "resources/controller.json"
"""The archive member that tells `cosim run --controller-fmu` the kind, scenario and sizes."""


@dataclass(frozen=True)
class Variable:
    """One model variable of the controller FMU (`count` > 1: an array of FMI 3.0)."""

    name: str
    vr: int
    type: str  # "Real" or "Integer"
    causality: str  # input, parameter, output, independent
    variability: str
    unit: str | None
    description: str
    start: float | None = None
    minimum: float | None = None
    count: int = 1


def scalar_variables(n_min: int, n_max: int, dt: float) -> list[Variable]:
    """The scalar variables, in value-reference order (time first)."""
    v = Variable
    return [
        v("time", 0, "Real", "independent", "continuous", "s", "Simulation time"),
        v("position_measured", 1, "Real", "input", "continuous", "m", "Measured position y_k", 0.0),
        v("target", 2, "Real", "input", "continuous", "m", "Set point of the next move request", 0.0),
        v("motion_time", 3, "Real", "input", "continuous", "s", "Motion time of the next move request", 0.0, 0.0),
        v("move_request", 4, "Integer", "input", "discrete", None, "Each change is a new move request", 0.0),
        v(
            "sample_offset",
            5,
            "Real",
            "parameter",
            "fixed",
            "s",
            "Samples are at communication points t with t + sample_offset = k dt",
            0.0,
        ),
        v("current", 6, "Real", "output", "discrete", "A", "Current to apply now, u_0 of the plan"),
        v("disturbance_estimate", 7, "Real", "output", "discrete", "A", "Disturbance estimate d-hat (0: EOMPC)"),
        v("current_target", 8, "Real", "output", "discrete", "A", "Steady-state current target u_ref"),
        v("horizon", 9, "Integer", "output", "discrete", None, "Horizon N chosen"),
        v("k_star", 10, "Integer", "output", "discrete", None, "Remaining requested motion time K* [samples]"),
        v("status", 11, "Integer", "output", "discrete", None, "enum eompc_status (>= 0) or an eompc_error (< 0)"),
        v("qps", 12, "Integer", "output", "discrete", None, "QPs solved this sample"),
        v("iterations", 13, "Integer", "output", "discrete", None, "QP iterations this sample"),
        v("sample_time", 14, "Real", "output", "constant", "s", "Sample time dt of the controller", dt),
        v("horizon_min", 15, "Integer", "output", "constant", None, "Shortest settling horizon N_min", n_min),
        v("horizon_max", 16, "Integer", "output", "constant", None, "Longest horizon N_max", n_max),
    ]


def plan_variables(n_max: int, fmi_version: int) -> list[Variable]:
    """The plan outputs: two arrays (FMI 3.0) or their elements as scalars (FMI 2.0)."""
    u_text, y_text = "Planned current u_i", "Planned position y_i"
    if fmi_version == 3:
        return [
            Variable("plan_current", 20, "Real", "output", "discrete", "A", u_text, count=n_max),
            Variable("plan_position", 21, "Real", "output", "discrete", "m", y_text, count=n_max + 1),
        ]
    currents = [
        Variable(f"plan_current[{i}]", PLAN_CURRENT_VR0 + i, "Real", "output", "discrete", "A", u_text)
        for i in range(n_max)
    ]
    positions = [
        Variable(f"plan_position[{i}]", PLAN_POSITION_VR0 + i, "Real", "output", "discrete", "m", y_text)
        for i in range(n_max + 1)
    ]
    return currents + positions


def build_controller_fmu(export: CExport, fmi_version: int, target: Path) -> Path:
    """Compile `export` into the FMI `fmi_version` co-simulation FMU `target`; return its path.

    Raises BuildError (one line) when the controller is not SISO, there is no C compiler or the
    sources do not compile.
    """
    _check(export, fmi_version)
    compiler = build.find_compiler()
    platform_dir, suffix = build.platform_folder(fmi_version)
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"controller_fmi{fmi_version}_") as work:
        root = Path(work)
        sources = root / "sources"
        c_files, include_dirs = _stage_sources(export, fmi_version, sources)
        token = _token(sources)
        (sources / "controller_fmu_config.h").write_text(_config_header(token, fmi_version))
        library = root / "binaries" / platform_dir / f"{MODEL_IDENTIFIER}{suffix}"
        library.parent.mkdir(parents=True)
        what = f"the {export.kind} controller FMU (FMI {fmi_version}.0)"
        own = [f for f in c_files if not f.startswith("daqp/")]
        daqp = daqp_objects(export, compiler, CFLAGS)  # the same for every export: compiled once, cached
        build.compile_library(compiler, sources, own, library, what, include_dirs, objects=daqp)
        variables = scalar_variables(export.n_min, export.n_max, export.dt) + plan_variables(export.n_max, fmi_version)
        description = model_description(export, fmi_version, token, variables)
        if fmi_version == 2:
            description = build.with_source_files(description, c_files)
        else:
            (sources / "buildDescription.xml").write_text(
                build.build_description(MODEL_IDENTIFIER, c_files, include_dirs)
            )
        (root / "modelDescription.xml").write_text(description)
        (root / "resources").mkdir()
        (root / RESOURCE).write_text(json.dumps(_resource(export), indent=2) + "\n")
        build.zip_atomically(root, target)
    return target


def _check(export: CExport, fmi_version: int) -> None:
    if fmi_version not in build.FMI_VERSIONS:
        raise ValueError(f"fmi_version: expected one of {build.FMI_VERSIONS} but found {fmi_version!r}")
    if export.m != 1 or export.p != 1:
        raise BuildError(
            f"the controller FMU is single-input single-output: expected m = p = 1 but the {export.kind} "
            f"controller of {export.scenario} has m = {export.m}, p = {export.p}"
        )


def _stage_sources(export: CExport, fmi_version: int, dest: Path) -> tuple[list[str], tuple[str, ...]]:
    """Copy the export (its layout kept), the glue and the FMI headers into `dest`; return the C files
    and include folders, relative to `dest`."""
    dest.mkdir(parents=True)
    root = Path(export.dir)
    for path in sorted(root.rglob("*")):  # the C of the export and its licences, nothing else found there
        if path.is_file() and (path.suffix in (".c", ".h") or path.name.startswith("LICENSE")):
            (dest / path.relative_to(root)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, dest / path.relative_to(root))
    shutil.copy2(GLUE_DIR / _INSTANCE, dest / _INSTANCE)
    for name in (*build.GLUE_HEADERS[fmi_version], *build.GLUE_SOURCES[fmi_version]):
        shutil.copy2(build.SHARED_GLUE_DIR / name, dest / name)
    for header in sorted((build.FMI_HEADERS_DIR / f"fmi{fmi_version}").glob("*.h")):
        shutil.copy2(header, dest / header.name)
    glue = [_INSTANCE, *build.GLUE_SOURCES[fmi_version]]
    c_files = [Path(s).as_posix() for s in export.sources] + glue
    include_dirs = (".", *(Path(d).as_posix() for d in export.include_dirs if Path(d).as_posix() != "."))
    return c_files, include_dirs


def _token(sources: Path) -> str:
    """A GUID from the staged sources: the same sources give the same token."""
    digest = hashlib.sha256()
    for path in sorted(p for p in sources.rglob("*") if p.is_file()):
        digest.update(path.relative_to(sources).as_posix().encode())
        digest.update(path.read_bytes())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=4)) + "}"


def _config_header(token: str, fmi_version: int) -> str:
    return (
        "/* Generated by cosim/export/fmu.py: the controller FMU's instantiation token and FMI version. */\n"
        "#ifndef CONTROLLER_FMU_CONFIG_H\n#define CONTROLLER_FMU_CONFIG_H\n"
        f'#define CTRL_TOKEN "{token}"\n#define CTRL_FMI_VERSION {fmi_version}\n#endif\n'
    )


def _resource(export: CExport) -> dict[str, object]:
    return {
        "kind": export.kind,
        "scenario": export.scenario,
        "dt": export.dt,
        "n": export.n,
        "nd": export.nd,
        "m": export.m,
        "p": export.p,
        "n_min": export.n_min,
        "n_max": export.n_max,
        "memory_bytes": export.memory_bytes,
        "table_bytes": export.table_bytes,
    }


_UNITS = {"s": 's="1"', "m": 'm="1"', "A": 'A="1"'}


def model_description(export: CExport, fmi_version: int, token: str, variables: list[Variable]) -> str:
    """The modelDescription.xml of the controller FMU (FMI 2.0 without its SourceFiles, which the
    build inserts)."""
    about = quoteattr(
        f"{export.kind} controller of scenario {export.scenario}, exported to C: dt = {export.dt:g} s, "
        f"N_max = {export.n_max}, n = {export.n}, nd = {export.nd}"
    )
    token_attribute = "guid" if fmi_version == 2 else "instantiationToken"
    version_only = (
        '\n    canNotUseMemoryManagementFunctions="true"\n    canGetAndSetFMUstate="false"\n'
        '    canSerializeFMUstate="false"/>'
        if fmi_version == 2
        else '\n    canGetAndSetFMUState="false"\n    canSerializeFMUState="false"\n    hasEventMode="false"\n'
        '    providesIntermediateUpdate="false"\n    canReturnEarlyAfterIntermediateUpdate="false"/>'
    )
    units = "".join(f'\n    <Unit name="{u}"><BaseUnit {b}/></Unit>' for u, b in _UNITS.items())
    categories = "".join(
        f'\n    <Category name="{name}"/>'
        for name in ("logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal")
    )
    body = _variables_2(variables) if fmi_version == 2 else _variables_3(variables)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription\n  fmiVersion="{fmi_version}.0"\n  modelName="{MODEL_IDENTIFIER}"\n'
        f'  {token_attribute}="{token}"\n  description={about}\n'
        '  generationTool="offset-free-eompc cosim export"\n  variableNamingConvention="structured"'
        + ('\n  numberOfEventIndicators="0"' if fmi_version == 2 else "")
        + ">\n\n"
        f'  <CoSimulation\n    modelIdentifier="{MODEL_IDENTIFIER}"\n'
        f'    canHandleVariableCommunicationStepSize="true"{version_only}\n\n'
        f"  <UnitDefinitions>{units}\n  </UnitDefinitions>\n\n"
        f"  <LogCategories>{categories}\n  </LogCategories>\n\n"
        f'  <DefaultExperiment startTime="0" stepSize="{export.dt!r}"/>\n\n'
        f"{body}\n</fmiModelDescription>\n"
    )


def _attributes(v: Variable) -> str:
    initial = {"output": ' initial="calculated"' if v.variability != "constant" else ' initial="exact"'}.get(
        v.causality, ' initial="exact"' if v.causality == "parameter" else ""
    )
    return (
        f'name="{v.name}" valueReference="{v.vr}" causality="{v.causality}" variability="{v.variability}"'
        f"{initial} description={quoteattr(v.description)}"
    )


def _number(value: float, type_: str) -> str:
    return str(int(value)) if type_ == "Integer" else repr(float(value))


def _values(v: Variable) -> str:
    """The unit, start and min attributes of `v` (those it has)."""
    unit = f' unit="{v.unit}"' if v.unit else ""
    start = f' start="{_number(v.start, v.type)}"' if v.start is not None else ""
    low = f' min="{_number(v.minimum, v.type)}"' if v.minimum is not None else ""
    return unit + start + low


def _variables_2(variables: list[Variable]) -> str:
    rows = [
        f"    <ScalarVariable {_attributes(v)}>\n      <{v.type}{_values(v)}/>\n    </ScalarVariable>"
        for v in variables
    ]
    index = {v.vr: i + 1 for i, v in enumerate(variables)}
    outputs = [v for v in variables if v.causality == "output"]
    unknowns = "".join(f'\n      <Unknown index="{index[v.vr]}"/>' for v in outputs)
    initial = "".join(f'\n      <Unknown index="{index[v.vr]}"/>' for v in outputs if v.variability != "constant")
    return (
        "  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n\n"
        f"  <ModelStructure>\n    <Outputs>{unknowns}\n    </Outputs>\n"
        f"    <InitialUnknowns>{initial}\n    </InitialUnknowns>\n  </ModelStructure>\n"
    )


def _variables_3(variables: list[Variable]) -> str:
    rows = []
    for v in variables:
        element = "Float64" if v.type == "Real" else "Int32"
        if v.count > 1:  # an array: its size, no start
            dimension = f'\n      <Dimension start="{v.count}"/>\n    </{element}>'
            rows.append(f"    <{element} {_attributes(v)}{_values(v)}>{dimension}")
        else:
            rows.append(f"    <{element} {_attributes(v)}{_values(v)}/>")
    outputs = [v for v in variables if v.causality == "output"]
    structure = "".join(f'\n    <Output valueReference="{v.vr}"/>' for v in outputs)
    structure += "".join(
        f'\n    <InitialUnknown valueReference="{v.vr}"/>' for v in outputs if v.variability != "constant"
    )
    return (
        "  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n\n"
        f"  <ModelStructure>{structure}\n  </ModelStructure>\n"
    )
