"""Memory safety of the flexible axis: its FMUs' sources/ built with AddressSanitizer and
UndefinedBehaviorSanitizer into the shared test driver (sanitizer_driver.c): thousands of
instantiate/step/state/free cycles (both friction models, stick-slip included) and every bad value
(see sanitizer_harness.py)."""

from __future__ import annotations

import pytest
from fmu_harness import VERSIONS
from sanitizer_harness import run_sanitized


@pytest.mark.parametrize("version", VERSIONS)
def test_sanitized_cycles_and_bad_values_report_no_error(sanitizer, axis_unzipped, tmp_path, version):
    run_sanitized(sanitizer, axis_unzipped[version], version, tmp_path)
