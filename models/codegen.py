"""C headers generated at build time from a plant's data files.

- ``model_variables.h`` from the model description: value references, names, types, causality,
  variability, start values and ranges (the C side's one variable table, so the XML stays the single
  place where value references are defined). The FMI 2.0 and FMI 3.0 descriptions of a plant must
  describe the same variables; :func:`compare_variables` checks that.
- ``<name>_table.h`` from each ``<name>.csv`` of a plant (the CSV is the source of truth).
"""

from __future__ import annotations

import csv
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

from models.errors import BuildError

_TYPES_FMI2 = {"Real": "TYPE_REAL", "Integer": "TYPE_INTEGER", "Enumeration": "TYPE_INTEGER", "Boolean": "TYPE_BOOLEAN"}
_TYPES_FMI3 = {
    "Float64": "TYPE_REAL",
    "Int64": "TYPE_INTEGER",
    "Enumeration": "TYPE_INTEGER",
    "Boolean": "TYPE_BOOLEAN",
}


@dataclass(frozen=True)
class Variable:
    """One scalar model variable as the C table needs it."""

    name: str
    vr: int
    type: str  # TYPE_REAL, TYPE_INTEGER (also Enumeration), TYPE_BOOLEAN
    causality: str
    variability: str
    start: float
    min: float
    max: float


@dataclass(frozen=True)
class Description:
    """What the C code needs from one model description."""

    fmi_version: int
    model_identifier: str
    token: str
    variables: tuple[Variable, ...]


def _number(text: str | None, default: float) -> float:
    if text is None:
        return default
    if text in ("true", "false"):
        return 1.0 if text == "true" else 0.0
    return float(text)


def read_description(path: Path) -> Description:
    """Parse a plant's modelDescription.fmi2.xml or .fmi3.xml."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as error:
        raise BuildError(f"cannot read model description {path}: {error}") from None
    version = root.get("fmiVersion", "")
    if version.startswith("2."):
        fmi_version, token = 2, root.get("guid")
    elif version.startswith("3."):
        fmi_version, token = 3, root.get("instantiationToken")
    else:
        raise BuildError(f"{path}: fmiVersion expected 2.0 or 3.0 but found {version!r}")
    cosim = root.find("CoSimulation")
    if cosim is None or not token:
        raise BuildError(f"{path}: expected a CoSimulation element and a guid/instantiationToken")
    enum_ranges = _enumeration_ranges(root, fmi_version, path)
    model_variables = root.find("ModelVariables")
    elements = list(model_variables) if model_variables is not None else []
    if fmi_version == 2:
        elements = [element for element in elements if element.tag == "ScalarVariable"]
    variables = tuple(_variable(element, fmi_version, enum_ranges, path) for element in elements)
    return Description(fmi_version, _required(cosim, "modelIdentifier", path), token, variables)


def _required(element: ET.Element, attribute: str, path: Path) -> str:
    value = element.get(attribute)
    if value is None:
        raise BuildError(f"{path}: element <{element.tag}> has no attribute {attribute!r}")
    return value


def _variable(
    element: ET.Element, fmi_version: int, enum_ranges: dict[str, tuple[float, float]], path: Path
) -> Variable:
    """One model variable: a ScalarVariable and its type element (FMI 2.0), or a typed element (FMI 3.0)."""
    if fmi_version == 2:
        attributes = element[0]
        kind, default_variability, table = attributes.tag, "continuous", _TYPES_FMI2
    else:
        attributes = element
        kind, table = element.tag, _TYPES_FMI3
        default_variability = "continuous" if kind.startswith("Float") else "discrete"
    if kind not in table:
        raise BuildError(f"{path}: variable {element.get('name')!r} has type {kind}, expected one of {sorted(table)}")
    low, high = -math.inf, math.inf
    if kind == "Enumeration":
        low, high = enum_ranges[_required(attributes, "declaredType", path)]
    elif kind == "Boolean":
        low, high = 0.0, 1.0
    return Variable(
        name=_required(element, "name", path),
        vr=int(_required(element, "valueReference", path)),
        type=table[kind],
        causality=element.get("causality", "local"),
        variability=element.get("variability", default_variability),
        start=_number(attributes.get("start"), 0.0),
        min=_number(attributes.get("min"), low),
        max=_number(attributes.get("max"), high),
    )


def _enumeration_ranges(root: ET.Element, fmi_version: int, path: Path) -> dict[str, tuple[float, float]]:
    ranges = {}
    types = root.find("TypeDefinitions")
    for element in types if types is not None else []:
        items = element.findall("Enumeration/Item") if fmi_version == 2 else element.findall("Item")
        if items:
            values = [float(_required(item, "value", path)) for item in items]
            ranges[_required(element, "name", path)] = (min(values), max(values))
    return ranges


def compare_descriptions(first: Description, second: Description) -> None:
    """Raise BuildError unless both descriptions carry the same identifier, token and variables."""
    for field in ("model_identifier", "token"):
        a, b = getattr(first, field), getattr(second, field)
        if a != b:
            raise BuildError(
                f"model descriptions disagree on {field}: "
                f"FMI {first.fmi_version} has {a!r}, FMI {second.fmi_version} has {b!r}"
            )
    ours = {v.name: v for v in first.variables}
    theirs = {v.name: v for v in second.variables}
    if ours.keys() != theirs.keys():
        raise BuildError(
            f"model descriptions disagree on the variables: only in FMI {first.fmi_version}: "
            f"{sorted(ours.keys() - theirs.keys())}, "
            f"only in FMI {second.fmi_version}: {sorted(theirs.keys() - ours.keys())}"
        )
    for name, variable in ours.items():
        if variable != theirs[name]:
            raise BuildError(
                f"model descriptions disagree on variable {name!r}: "
                f"FMI {first.fmi_version} {variable} vs FMI {second.fmi_version} {theirs[name]}"
            )


def _c_double(value: float) -> str:
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    return repr(float(value))


def variables_header(description: Description, source: str) -> str:
    """The C table of model variables (included by instance.c only)."""
    rows = []
    for v in description.variables:
        offset = "0" if v.causality == "independent" else f"offsetof(ModelData, {v.name})"
        kinds = f"{v.type}, CAUSALITY_{v.causality.upper()}, VARIABILITY_{v.variability.upper()}"
        numbers = f"{_c_double(v.start)}, {_c_double(v.min)}, {_c_double(v.max)}"
        rows.append(f'    {{{v.vr}u, "{v.name}", {kinds}, {offset}, {numbers}}},')
    return "\n".join(
        [
            f"/* Generated by models/codegen.py from {source}: do not edit. */",
            "#ifndef MODEL_VARIABLES_H",
            "#define MODEL_VARIABLES_H",
            "#include <math.h>",
            "#include <stddef.h>",
            '#include "model.h"',
            f'#define MODEL_TOKEN "{description.token}"',
            "static const ModelVariable MODEL_VARIABLES[] = {",
            *rows,
            "};",
            "#define MODEL_VARIABLE_COUNT (sizeof MODEL_VARIABLES / sizeof MODEL_VARIABLES[0])",
            "#endif",
            "",
        ]
    )


def read_table(path: Path) -> tuple[list[float], list[float]]:
    """Read a periodic table CSV (position, value; '#' comment lines; one header row).

    The first position must be 0, positions strictly increasing, and the last row must repeat the
    first value (it closes the period, whose length is the last position).
    """
    positions: list[float] = []
    values: list[float] = []
    for number, row in enumerate(_data_rows(path), start=2):
        try:
            x, y = (float(cell) for cell in row)
        except ValueError:
            raise BuildError(f"{path}: data row {number} expected two numbers but found {row}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise BuildError(f"{path}: data row {number} expected finite numbers but found {row}")
        positions.append(x)
        values.append(y)
    _check_period(path, positions, values)
    return positions, values


def _data_rows(path: Path) -> list[list[str]]:
    """The rows of a CSV after its header, without '#' comment lines and empty rows."""
    try:
        with path.open(newline="") as handle:
            rows = [row for row in csv.reader(line for line in handle if not line.lstrip().startswith("#")) if row]
    except OSError as error:
        raise BuildError(f"cannot read table {path}: {error}") from None
    return rows[1:]


def _check_period(path: Path, positions: list[float], values: list[float]) -> None:
    if len(positions) < 3:
        raise BuildError(f"{path}: expected at least 3 data rows but found {len(positions)}")
    if positions[0] != 0.0:
        raise BuildError(f"{path}: the first position must be 0 but is {positions[0]}")
    if any(b <= a for a, b in pairwise(positions)):
        raise BuildError(f"{path}: positions must increase strictly")
    if values[-1] != values[0]:
        raise BuildError(
            f"{path}: the last row closes the period, its value must equal the first ({values[0]}) but is {values[-1]}"
        )


def table_header(positions: list[float], values: list[float], prefix: str, source: str) -> str:
    """The C arrays of a periodic table: ``<PREFIX>_ROWS``, ``<PREFIX>_X`` and ``<PREFIX>_Y``."""

    def block(numbers: list[float]) -> str:
        return ",\n".join("    " + ", ".join(repr(n) for n in numbers[i : i + 6]) for i in range(0, len(numbers), 6))

    return "\n".join(
        [
            f"/* Generated by models/codegen.py from {source}: do not edit. */",
            f"#ifndef {prefix}_TABLE_H",
            f"#define {prefix}_TABLE_H",
            f"#define {prefix}_ROWS {len(positions)}",
            f"static const double {prefix}_X[{prefix}_ROWS] = {{",
            block(positions),
            "};",
            f"static const double {prefix}_Y[{prefix}_ROWS] = {{",
            block(values),
            "};",
            "#endif",
            "",
        ]
    )
