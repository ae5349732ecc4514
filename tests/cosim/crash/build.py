"""A copy of the linear motor FMU that crashes (a NULL dereference, SIGSEGV) in the step from
t = CRASH_TIME when its mass is CRASH_MASS, and hangs in that step when its mass is HANG_MASS: the
shipped sources, built by models/build.py with the test's wrapper of instance_do_step linked in
(`-Wl,--wrap`); nothing of it is in the shipped FMU."""

from __future__ import annotations

import os
import shlex
from pathlib import Path

from models import build

CRASH_MASS = 4.321
HANG_MASS = 4.322  # that step never returns instead
CRASH_TIME = 2.5
_WRAPPER = Path(__file__).resolve().parent / "crash_step.c"


def build_crashing_fmu(folder: Path, fmi_version: int = 2) -> Path:
    compiler = build.find_compiler()
    old = os.environ.get("CC")
    os.environ["CC"] = shlex.join([*compiler, "-Wl,--wrap=instance_do_step", str(_WRAPPER)])
    try:
        built = build.build_fmu("linear_motor", fmi_version, Path(folder))
    finally:
        if old is None:
            os.environ.pop("CC", None)
        else:
            os.environ["CC"] = old
    return built.rename(built.with_name(f"crashing_motor_fmi{fmi_version}.fmu"))
