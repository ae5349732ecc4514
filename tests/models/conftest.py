"""Fixtures for the plant FMU tests: each plant's two FMUs built once per session with the package's
build function (`fmus`, `unzipped`, `descriptions`, `sim` for the linear motor; the same with an
`axis_` prefix for the flexible axis).

The tests import `models.build` and `models.errors` rather than names from `models` itself: under
plain `pytest` with an editable install, the folder tests/models can shadow the package `models`
as a namespace package (pytest puts tests/ first on sys.path), while its submodules still resolve.
"""

from __future__ import annotations

from pathlib import Path

import flexible_axis_harness
import linear_motor_harness
import pytest
from fmpy import extract, read_model_description
from fmu_harness import VERSIONS
from sanitizer_harness import sanitizer_compiler

from models.build import build_fmu


def _build(plant: str, tmp_path_factory) -> dict[int, Path]:
    out = tmp_path_factory.mktemp(f"{plant}_fmus")
    return {version: build_fmu(plant, version, out) for version in VERSIONS}


def _unzip(fmus: dict[int, Path], tmp_path_factory) -> dict[int, Path]:
    return {v: Path(extract(str(path), str(tmp_path_factory.mktemp(f"{path.stem}_")))) for v, path in fmus.items()}


def _describe(fmus: dict[int, Path]) -> dict:
    return {v: read_model_description(str(path)) for v, path in fmus.items()}


def _sims(make, unzipped, descriptions):
    """Factory: open(version, initialise=True, **parameters) -> a Sim; all are freed afterwards."""
    opened = []

    def open_sim(version: int, initialise: bool = True, **parameters):
        s = make(unzipped[version], descriptions[version], version)
        opened.append(s)
        for name, value in parameters.items():
            s.set(name, value)
        if initialise:
            s.initialise()
        return s

    return open_sim, opened


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[int, Path]:
    """Both linear-motor FMUs, built once into a temporary folder with models.build_fmu."""
    return _build("linear_motor", tmp_path_factory)


@pytest.fixture(scope="session")
def unzipped(fmus, tmp_path_factory) -> dict[int, Path]:
    return _unzip(fmus, tmp_path_factory)


@pytest.fixture(scope="session")
def descriptions(fmus):
    return _describe(fmus)


@pytest.fixture
def sim(unzipped, descriptions):
    """Factory: sim(version, initialise=True, **parameters) -> a linear-motor Sim."""
    open_sim, opened = _sims(linear_motor_harness.Sim, unzipped, descriptions)
    yield open_sim
    for s in opened:
        s.free()


@pytest.fixture(scope="session")
def axis_fmus(tmp_path_factory) -> dict[int, Path]:
    """Both flexible-axis FMUs, built once into a temporary folder with models.build_fmu."""
    return _build("flexible_axis", tmp_path_factory)


@pytest.fixture(scope="session")
def axis_unzipped(axis_fmus, tmp_path_factory) -> dict[int, Path]:
    return _unzip(axis_fmus, tmp_path_factory)


@pytest.fixture(scope="session")
def axis_descriptions(axis_fmus):
    return _describe(axis_fmus)


@pytest.fixture
def axis_sim(axis_unzipped, axis_descriptions):
    """Factory: axis_sim(version, initialise=True, **parameters) -> a flexible-axis Sim."""
    open_sim, opened = _sims(flexible_axis_harness.Sim, axis_unzipped, axis_descriptions)
    yield open_sim
    for s in opened:
        s.free()


@pytest.fixture(scope="session")
def sanitizer(tmp_path_factory) -> list[str]:
    """The C compiler command with a working AddressSanitizer (else the sanitizer tests skip)."""
    return sanitizer_compiler(tmp_path_factory.mktemp("sanitizer_probe"))
