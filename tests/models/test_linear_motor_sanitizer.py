"""Memory safety of the linear motor: each FMU's sources/ built with AddressSanitizer and
UndefinedBehaviorSanitizer into the test driver (sanitizer_driver.c) that runs thousands of
instantiate/step/state/free cycles and every bad-value case (see sanitizer_harness.py)."""

from __future__ import annotations

import pytest
from fmu_harness import VERSIONS
from sanitizer_harness import run_sanitized


@pytest.mark.parametrize("version", VERSIONS)
def test_sanitized_cycles_and_bad_values_report_no_error(sanitizer, unzipped, tmp_path, version):
    run_sanitized(sanitizer, unzipped[version], version, tmp_path)
