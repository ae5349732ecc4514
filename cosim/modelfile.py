"""Model files: TOML with a `[model]` table holding the keys of a scenario's `[controller.model]`
(dt, A, B, C), which `[controller.model] file = ...` and `cosim run --model` read, and an informational
`[identification]` table, as `cosim identify` writes them.
"""

from __future__ import annotations

from dataclasses import fields
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

import controller as ctl
from cosim.errors import InputError
from cosim.tomlio import dumps_key, dumps_value

if TYPE_CHECKING:
    from cosim.identify import Identification

__all__ = ["ModelFileError", "write_model", "read_model"]


class ModelFileError(InputError):
    """A model file that cannot be read or is not a valid model; the message names the key."""


def write_model(path: Path, identification: Identification) -> Path:
    """Write the identified model as a TOML model file; returns the path."""
    result, model = identification, identification.model
    s = result.settings
    lines = [
        f"# Identified from {Path(result.fmu).name} by cosim identify: x+ = A x + B u, y = C x",
        "[model]",
        f"dt = {dumps_value(model.dt)}",
        f"A = {dumps_value(model.A.tolist())}",
        f"B = {dumps_value(model.B.tolist())}",
        f"C = {dumps_value(model.C.tolist())}",
        "",
        "[identification]  # informational: how the model was obtained",
        f"fmu = {dumps_value(str(result.fmu))}",
        f"date = {dumps_value(datetime.now(UTC).isoformat(timespec='seconds'))}",
        f"order = {result.order}",
        f"poles_real = {dumps_value(result.poles.real.tolist())}",
        f"poles_imag = {dumps_value(result.poles.imag.tolist())}",
        f"dc_gain = {dumps_value(result.dc_gain)}",
        f"dc_gain_kind = {dumps_value(result.dc_gain_kind)}  # velocity: m/s per A; static: m per A",
        f"fit_percent = {dumps_value(result.fit_percent)}  # on the validation segment, simulated",
        f"nrmse = {dumps_value(result.nrmse)}",
        "",
        "[identification.settings]",
        *(f"{f.name} = {dumps_value(getattr(s, f.name))}" for f in fields(s)),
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
