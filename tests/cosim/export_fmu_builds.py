"""Controller FMUs for the tests, exported and built once per test session and shared by the
test_export_fmu*.py files: `controller_fmu(scenario, kind, version, sets)` returns the FMU's path."""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

from cosim.export.fmu import build_controller_fmu
from cosim.export.generate import CExport, export_c
from cosim.scenario import Scenario, load

_FOLDER = Path(tempfile.mkdtemp(prefix="test-controller-fmus-"))
atexit.register(shutil.rmtree, _FOLDER, True)
_EXPORTS: dict[tuple[str, str, tuple[str, ...]], CExport] = {}
_FMUS: dict[tuple[str, str, tuple[str, ...], int], Path] = {}


def scenario(name: str, sets: tuple[str, ...] = ()) -> Scenario:
    return load(name, list(sets))


def exported(name: str, kind: str, sets: tuple[str, ...] = ()) -> CExport:
    """The C export of `kind` for scenario `name` with `sets` applied (written once)."""
    key = (name, kind, sets)
    if key not in _EXPORTS:
        folder = _FOLDER / f"{name}-{kind}-{len(_EXPORTS)}"
        _EXPORTS[key] = export_c(scenario(name, sets), kind, folder / "c")
    return _EXPORTS[key]


def controller_fmu(name: str, kind: str, version: int, sets: tuple[str, ...] = ()) -> Path:
    """The FMI `version` controller FMU of that export (built once)."""
    key = (name, kind, sets, version)
    if key not in _FMUS:
        export = exported(name, kind, sets)
        target = export.dir.parent / f"{name}_{kind}_fmi{version}.fmu"
        _FMUS[key] = build_controller_fmu(export, version, target)
    return _FMUS[key]
