"""The controller FMU's C code (its own sources/: the exported step, DAQP and the FMI glue) under
AddressSanitizer and UndefinedBehaviorSanitizer, driven by export_fmu_sanitizer_driver.c: CYCLES
samples with move requests, then NaN, infinite and out-of-range inputs and wrong calls (an error
status each, never a crash), a reset and more samples. A test-only build: the FMUs stay unsanitised."""

from __future__ import annotations

import os
import re
import subprocess
import zipfile
from pathlib import Path

import pytest
from export_fmu_builds import controller_fmu, exported

from cosim.export.binding import daqp_objects
from models.build import find_compiler

HERE = Path(__file__).resolve().parent
CYCLES = 3000
FLAGS = [
    "-std=c99",
    "-g",
    "-O0",
    "-fno-omit-frame-pointer",
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
]
ENV = {
    **os.environ,
    "ASAN_OPTIONS": "detect_leaks=1:halt_on_error=1:abort_on_error=0",
    "UBSAN_OPTIONS": "print_stacktrace=1",
}


@pytest.fixture(scope="module")
def sanitizer(tmp_path_factory) -> list[str]:
    """The compiler, once a deliberate heap overflow is shown to be caught (else skip)."""
    compiler = find_compiler()
    folder = tmp_path_factory.mktemp("probe")
    probe = folder / "probe.c"
    probe.write_text("#include <stdlib.h>\nint main(void){char *p = malloc(4); p[4] = 1; free(p); return 0;}\n")
    built = subprocess.run(
        [*compiler, "-g", "-fsanitize=address", str(probe), "-o", str(folder / "probe")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    if built.returncode != 0:
        pytest.skip(f"AddressSanitizer runtime is not available ({compiler[0]}: {built.stderr.strip()[-200:]})")
    ran = subprocess.run([str(folder / "probe")], capture_output=True, text=True, env=ENV, timeout=60)
    if "AddressSanitizer" not in ran.stderr:
        pytest.skip(f"AddressSanitizer does not report here (exit {ran.returncode})")
    return compiler


@pytest.mark.parametrize("version", [2, 3])
def test_controller_fmu_runs_clean_under_asan_and_ubsan(sanitizer, version, tmp_path):
    fmu = controller_fmu("paper", "offset-free-eompc", version)
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(tmp_path)
        description = archive.read("modelDescription.xml").decode()
    token = re.search(r'(?:guid|instantiationToken)="([^"]+)"', description).group(1)
    sources = tmp_path / "sources"
    driver = tmp_path / "driver"
    own = sorted(str(p) for p in sources.rglob("*.c") if p.relative_to(sources).parts[0] != "daqp")
    daqp = daqp_objects(exported("paper", "offset-free-eompc"), sanitizer, FLAGS)  # the FMU's DAQP, cached
    built = subprocess.run(
        [
            *sanitizer,
            *FLAGS,
            "-Wall",
            "-Wextra",
            f"-DFMI_MAJOR={version}",
            f"-DCYCLES={CYCLES}",
            "-I",
            str(sources),
            "-I",
            str(sources / "daqp" / "include"),
            str(HERE / "export_fmu_sanitizer_driver.c"),
            *own,
            *(str(o) for o in daqp),
            "-lm",
            "-o",
            str(driver),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert built.returncode == 0, built.stderr
    ran = subprocess.run([str(driver), token], capture_output=True, text=True, env=ENV, timeout=300)
    assert "Sanitizer" not in ran.stderr and "runtime error" not in ran.stderr, ran.stderr[-3000:]
    assert ran.returncode == 0, ran.stderr[-3000:]
    errors = int(re.search(r"errors logged (\d+)", ran.stdout).group(1))
    assert ran.stdout.strip() == f"cycles {CYCLES}, errors logged {errors}, failures 0"
    assert errors >= 20  # every bad input and wrong call was refused with a logged error
