"""Session-wide fixtures: FMUs are built once per test session into a temporary folder."""

import os

import pytest

from models.build import build_all


@pytest.fixture(scope="session", autouse=True)
def fmu_dir(tmp_path_factory):
    """Build the plant FMUs into a session folder (subprocesses inherit it through the environment).
    Built here, before any test: a command's first run announces its build on stderr, and a test run
    alone (pytest FILE) must see what it sees in the whole suite."""
    path = tmp_path_factory.mktemp("fmus")
    old = os.environ.get("COSIM_FMU_DIR")
    os.environ["COSIM_FMU_DIR"] = str(path)
    build_all(path)
    yield path
    if old is None:
        os.environ.pop("COSIM_FMU_DIR", None)
    else:
        os.environ["COSIM_FMU_DIR"] = old
