"""Fixtures for the plant FMU tests: each plant's two FMUs built once per session with the package's
build function.

- `plant_files(plant)`: the plant's FMUs, unzipped folders and model descriptions, by FMI version
  (built on first use);
- `open_sim(plant, version, initialise=True, **parameters)`: a Sim of the plant, freed after the test;
  `sim` and `axis_sim` are the same for the linear motor and the flexible axis;
- `sanitizer`: the compiler command for the AddressSanitizer builds.

The tests import `models.build` and `models.errors` rather than names from `models` itself: under
plain `pytest` with an editable install, the folder tests/models can shadow the package `models`
as a namespace package (pytest puts tests/ first on sys.path), while its submodules still resolve.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import pytest
from fmpy import extract, read_model_description
from fmu_harness import VERSIONS
from plants import HARNESSES
from sanitizer_harness import sanitizer_compiler

from models.build import build_fmu


@dataclass(frozen=True)
class PlantFiles:
    """One plant's FMUs, by FMI version: the archives, their unzipped folders, their descriptions."""

    fmus: dict[int, Path]
    unzipped: dict[int, Path]
    descriptions: dict[int, Any]


@pytest.fixture(scope="session")
def plant_files(tmp_path_factory) -> Callable[[str], PlantFiles]:
    """plant_files(plant) -> PlantFiles, built into a temporary folder with models.build_fmu on first use."""
    built: dict[str, PlantFiles] = {}

    def files(plant: str) -> PlantFiles:
        if plant not in built:
            out = tmp_path_factory.mktemp(f"{plant}_fmus")
            fmus = {version: build_fmu(plant, version, out) for version in VERSIONS}
            unzipped = {
                v: Path(extract(str(path), str(tmp_path_factory.mktemp(f"{path.stem}_")))) for v, path in fmus.items()
            }
            descriptions = {v: read_model_description(str(path)) for v, path in fmus.items()}
            built[plant] = PlantFiles(fmus, unzipped, descriptions)
        return built[plant]

    return files


@pytest.fixture
def open_sim(plant_files) -> Iterator[Callable[..., Any]]:
    """Factory: open_sim(plant, version, initialise=True, **parameters) -> a Sim; all are freed afterwards."""
    opened = []

    def open_one(plant: str, version: int, initialise: bool = True, **parameters):
        files = plant_files(plant)
        s = HARNESSES[plant].Sim(files.unzipped[version], files.descriptions[version], version)
        opened.append(s)
        for name, value in parameters.items():
            s.set(name, value)
        if initialise:
            s.initialise()
        return s

    yield open_one
    for s in opened:
        s.free()


@pytest.fixture
def sim(open_sim):
    """Factory: sim(version, initialise=True, **parameters) -> a linear-motor Sim."""
    return partial(open_sim, "linear_motor")


@pytest.fixture
def axis_sim(open_sim):
    """Factory: axis_sim(version, initialise=True, **parameters) -> a flexible-axis Sim."""
    return partial(open_sim, "flexible_axis")


@pytest.fixture(scope="session")
def sanitizer(tmp_path_factory) -> list[str]:
    """The C compiler command with a working AddressSanitizer (else the sanitizer tests skip)."""
    return sanitizer_compiler(tmp_path_factory.mktemp("sanitizer_probe"))
