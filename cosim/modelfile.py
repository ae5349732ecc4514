"""Model files: TOML with a `[model]` table holding the keys of a scenario's `[controller.model]`
(dt, A, B, C), which `[controller.model] file = ...` and `cosim run --model` read; a `[friction]`
table with the friction the identification found (`read_friction`; the scenario reader ignores it);
and an informational `[identification]` table, as `cosim identify` writes them.

`[friction]` follows docs/conventions.md §4: currents at the model's input, u_eff = u + d with
d = offset_A - coulomb_A sign(v) while the axis moves (v its velocity, positive towards larger
positions), and breakaway_A the largest current the axis was seen to hold at standstill (absent: not
seen).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

import controller as ctl
from cosim.errors import InputError
from cosim.tomlio import dumps_key, dumps_value

if TYPE_CHECKING:
    from cosim.identify import Identification
    from cosim.identify_fit import Friction

__all__ = ["ModelFileError", "write_model", "read_model", "read_friction"]


class ModelFileError(InputError):
    """A model file that cannot be read or is not a valid model; the message names the key."""


def _friction_lines(result: Identification) -> list[str]:
    f = result.friction
    lines = [
        "[friction]  # currents at the input: u_eff = u + d, d = offset_A - coulomb_A sign(v) while moving",
        f"coulomb_A = {dumps_value(f.coulomb_A)}  # Coulomb level [A]",
        f"offset_A = {dumps_value(f.offset_A)}  # constant disturbance current [A]",
    ]
    if f.breakaway_A is not None:
        lines.append(f"breakaway_A = {dumps_value(f.breakaway_A)}  # largest current held at standstill [A]")
    return lines


def write_model(path: Path, identification: Identification) -> Path:
    """Write the identified model and friction as a TOML model file; returns the path."""
    result, model, e = identification, identification.model, identification.evidence
    s = result.settings
    lines = [
        f"# Identified from {Path(result.fmu).name} by cosim identify: x+ = A x + B u, y = C x",
        "[model]",
        f"dt = {dumps_value(model.dt)}",
        f"A = {dumps_value(model.A.tolist())}",
        f"B = {dumps_value(model.B.tolist())}",
        f"C = {dumps_value(model.C.tolist())}",
        "",
        *_friction_lines(result),
        "",
        "[identification]  # informational: how the model was obtained",
        f"fmu = {dumps_value(str(result.fmu))}",
        f"date = {dumps_value(datetime.now(UTC).isoformat(timespec='seconds'))}",
        f"order = {result.order}",
        f"poles_real = {dumps_value(result.poles.real.tolist())}",
        f"poles_imag = {dumps_value(result.poles.imag.tolist())}",
        f"dc_gain = {dumps_value(result.dc_gain)}",
        f"dc_gain_kind = {dumps_value(result.dc_gain_kind)}  # velocity: m/s per A; static: m per A",
        f"fit_percent = {dumps_value(result.fit_percent)}  # on the validation data, simulated, friction included",
        f"nrmse = {dumps_value(result.nrmse)}",
        f"used_fraction = {dumps_value(result.used_fraction)}  # estimation samples of one-direction motion",
        "",
        "[identification.integrator]",
        f"integrator = {dumps_value(e.integrator)}",
        f"decided_by = {dumps_value(e.decided_by)}",
        f"reason = {dumps_value(e.reason())}",
        "",
        "[identification.settings]",
        *(f"{f.name} = {dumps_value(getattr(s, f.name))}" for f in fields(s) if getattr(s, f.name) is not None),
    ]
    if result.parameters:
        lines += ["", "[identification.parameters]"]
        lines += [f"{dumps_key(k)} = {dumps_value(v)}" for k, v in result.parameters.items()]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_model(path: Path) -> ctl.LTIModel:
    """The `[model]` table of a model file (dt, A, B, C) as an LTIModel: the scenario reader's
    checks (key and line in every error), then the model's shape checks."""
    from cosim.scenario import ScenarioError, load_model

    try:
        m = load_model(Path(path))
        return m.lti()
    except ScenarioError as exc:
        raise ModelFileError(str(exc)) from None
    except ctl.ControllerError as exc:
        raise ModelFileError(f"{path}: model.{exc}") from None


def read_friction(path: Path) -> Friction | None:
    """The `[friction]` table of a model file (None when it has none), its values checked."""
    from cosim.identify_fit import Friction

    read_model(path)  # the file exists, is TOML and has a valid model
    table = tomllib.loads(Path(path).read_text(encoding="utf-8")).get("friction")
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ModelFileError(f"{path}: friction: expected a table with coulomb_A, offset_A, breakaway_A")
    unknown = sorted(set(table) - {"coulomb_A", "offset_A", "breakaway_A"})
    if unknown:
        raise ModelFileError(f"{path}: friction.{unknown[0]}: unknown key, expected coulomb_A, offset_A, breakaway_A")

    def number(key: str, default: float | None) -> float | None:
        value = table.get(key, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ModelFileError(f"{path}: friction.{key}: expected a finite number of amperes, found {value!r}")
        return float(value)

    if "coulomb_A" not in table:
        raise ModelFileError(f"{path}: friction: missing key 'coulomb_A'")
    coulomb, offset = number("coulomb_A", None), number("offset_A", 0.0)
    assert coulomb is not None and offset is not None
    return Friction(coulomb_A=coulomb, offset_A=offset, breakaway_A=number("breakaway_A", None))
