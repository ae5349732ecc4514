"""Plant FMUs the tests build with tools other than this project's own (pythonfmu)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent


def build_carriage(out: Path) -> Path:
    """Build `carriage.py` into `out/Carriage.fmu` with `pythonfmu build` (offline: the installed package)."""
    out.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(HERE / "carriage.py"), "-d", str(out)],
        check=True,
        capture_output=True,
        text=True,
    )
    return out / "Carriage.fmu"
