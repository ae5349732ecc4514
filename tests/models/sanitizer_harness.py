"""Memory-safety runs of a plant FMU: its own sources/ built with AddressSanitizer and
UndefinedBehaviorSanitizer into the plant-independent test driver sanitizer_driver.c. A separate
test-only build: the shipped FMUs stay unsanitised. The `sanitizer` fixture (conftest.py) probes the
toolchain once."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from models.build import find_compiler

HERE = Path(__file__).resolve().parent
CYCLES = 3000
FLAGS = [
    "-std=c99",
    "-g",
    "-O1",
    "-fno-omit-frame-pointer",
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
]
ENV = {
    **os.environ,
    "ASAN_OPTIONS": "detect_leaks=1:halt_on_error=1:abort_on_error=0",
    "UBSAN_OPTIONS": "print_stacktrace=1",
}


def sanitizer_compiler(folder: Path) -> list[str]:
    """The compiler command, once a deliberate heap overflow is shown to be caught (else skip)."""
    compiler = find_compiler()
    probe = folder / "probe.c"
    probe.write_text("#include <stdlib.h>\nint main(void){char *p = malloc(4); p[4] = 1; free(p); return 0;}\n")
    built = subprocess.run(
        [*compiler, "-g", "-fsanitize=address", str(probe), "-o", str(folder / "probe")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    if built.returncode != 0:
        pytest.skip(
            f"AddressSanitizer runtime is not available ({compiler[0]}: {built.stderr.strip().splitlines()[-1:]})"
        )
    ran = subprocess.run([str(folder / "probe")], capture_output=True, text=True, env=ENV, timeout=60)
    if "AddressSanitizer" not in ran.stderr:
        pytest.skip(
            f"AddressSanitizer does not report in this environment (exit {ran.returncode}: {ran.stderr[-200:]!r})"
        )
    return compiler


def run_sanitized(compiler: list[str], unzip_dir: Path, version: int, folder: Path) -> None:
    """Build sanitizer_driver.c with the FMU's sources/ and run CYCLES cycles; assert no report."""
    sources = unzip_dir / "sources"
    driver = folder / f"driver{version}"
    c_files = sorted(str(p) for p in sources.glob("*.c"))
    built = subprocess.run(
        [
            *compiler,
            *FLAGS,
            "-Wall",
            "-Wextra",
            f"-DFMI_MAJOR={version}",
            "-I",
            str(sources),
            str(HERE / "sanitizer_driver.c"),
            *c_files,
            "-lm",
            "-o",
            str(driver),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert built.returncode == 0, built.stderr
    assert "warning" not in built.stderr, built.stderr
    ran = subprocess.run([str(driver), str(CYCLES)], capture_output=True, text=True, env=ENV, timeout=120)
    assert "ERROR: AddressSanitizer" not in ran.stderr, ran.stderr[-3000:]
    assert "ERROR: LeakSanitizer" not in ran.stderr, ran.stderr[-3000:]
    assert "runtime error" not in ran.stderr, ran.stderr[-3000:]
    assert ran.returncode == 0, ran.stdout + ran.stderr[-3000:]
    assert ran.stdout.startswith(f"cycles={CYCLES} ") and "failures=0" in ran.stdout
    print(ran.stdout.strip())
