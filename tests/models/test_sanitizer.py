"""Memory safety of every plant: each FMU's sources/ built with AddressSanitizer and
UndefinedBehaviorSanitizer into the shared test driver (sanitizer_driver.c), which runs thousands of
instantiate/step/state/free cycles (every friction model, stick-slip included) and every bad value
(see sanitizer_harness.py)."""

from __future__ import annotations

import pytest
from fmu_harness import VERSIONS
from plants import PLANTS
from sanitizer_harness import run_sanitized


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", VERSIONS)
def test_sanitized_cycles_and_bad_values_report_no_error(sanitizer, plant_files, tmp_path, plant, version):
    run_sanitized(sanitizer, plant_files(plant).unzipped[version], version, tmp_path)
