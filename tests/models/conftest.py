"""Fixtures for the plant FMU tests: both FMUs built once per session with the package's build function.

The tests import `models.build` and `models.errors` rather than names from `models` itself: under
plain `pytest` with an editable install, the folder tests/models can shadow the package `models`
as a namespace package (pytest puts tests/ first on sys.path), while its submodules still resolve.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from linear_motor_harness import VERSIONS, Sim

from models.build import build_fmu


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[int, Path]:
    """Both FMUs, built once into a temporary folder with models.build_fmu."""
    out = tmp_path_factory.mktemp("model_fmus")
    return {version: build_fmu("linear_motor", version, out) for version in VERSIONS}


@pytest.fixture(scope="session")
def unzipped(fmus, tmp_path_factory) -> dict[int, Path]:
    return {v: Path(extract(str(path), str(tmp_path_factory.mktemp(f"fmi{v}")))) for v, path in fmus.items()}


@pytest.fixture(scope="session")
def descriptions(fmus):
    return {v: read_model_description(str(path)) for v, path in fmus.items()}


@pytest.fixture
def sim(unzipped, descriptions):
    """Factory: sim(version, initialise=True, **parameters) -> a Sim; all are freed after the test."""
    opened: list[Sim] = []

    def open_sim(version: int, initialise: bool = True, **parameters) -> Sim:
        s = Sim(unzipped[version], descriptions[version], version)
        opened.append(s)
        for name, value in parameters.items():
            s.set(name, value)
        if initialise:
            s.initialise()
        return s

    yield open_sim
    for s in opened:
        s.free()
