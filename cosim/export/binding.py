"""A thin ctypes binding of an exported C step: compile it into a shared library and call it from Python.

For tests and benchmarks (the C step against the Python controller on the same inputs) and for
``export_c``'s memory figure. Not a controller kind of its own: the master runs the C step as a
controller FMU (``cosim run --controller-fmu``).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.errors import FailureError

if TYPE_CHECKING:
    from cosim.export.generate import CExport

__all__ = ["CStep", "CStepResult", "compile_library", "daqp_objects", "memory_bytes", "CFLAGS"]

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra")


class CStepResult(NamedTuple):
    """One call of eompc_step, as :class:`controller.ControlStep` names its fields."""

    u: NDArray[np.float64]
    n: int
    k_star: int
    status: int
    """enum eompc_status (>= 0) or enum eompc_error (< 0)."""
    qps: int
    iterations: int
    x_hat: NDArray[np.float64]
    d_hat: NDArray[np.float64]
    u_ref: NDArray[np.float64]


def _output_type(export: CExport) -> type[ctypes.Structure]:
    double = ctypes.c_double
    fields = [
        ("u", double * export.m),
        ("x_hat", double * export.n),
        ("d_hat", double * max(export.nd, 1)),
        ("u_ref", double * export.m),
        ("n", ctypes.c_int),
        ("k_star", ctypes.c_int),
        ("status", ctypes.c_int),
        ("qps", ctypes.c_int),
        ("iterations", ctypes.c_int),
    ]
    return type("eompc_output", (ctypes.Structure,), {"_fields_": fields})


def compile_library(export: CExport, out: Path, flags: Sequence[str] = CFLAGS) -> Path:
    """Compile the export into the shared library ``out``; a FailureError with the compiler's first lines.

    DAQP's objects are the same for every export: they are compiled once per compiler and flags into
    the cache (next to the FMUs) and linked from there (3 s of the 3.4 s a build takes)."""
    from models.build import find_compiler

    compiler = find_compiler()
    own = [s for s in export.sources if s.parts[0] != "daqp"]
    daqp = daqp_objects(export, compiler, flags)
    command = [*compiler, *flags, "-shared", "-o", str(out)]
    command += [f"-I{export.dir / d}" for d in export.include_dirs]
    command += [str(export.dir / s) for s in own] + [str(o) for o in daqp] + ["-lm"]
    _run(command, f"the exported C step in {export.dir}")
    return out


def _run(command: list[str], what: str) -> None:
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        first = " ".join(done.stderr.strip().splitlines()[:3])
        raise FailureError(f"{what} did not compile: {first}")


def daqp_objects(export: CExport, compiler: list[str], flags: Sequence[str]) -> list[Path]:
    """DAQP's object files for these flags, from the cache or compiled into it (atomically, by rename)."""
    from models.build import default_fmu_dir

    sources = sorted(s for s in export.sources if s.parts[0] == "daqp")
    digest = hashlib.sha256(" ".join([*compiler, *flags]).encode())
    for s in sources:
        digest.update((export.dir / s).read_bytes())
    for h in sorted((export.dir / "daqp" / "include").glob("*.h")):
        digest.update(h.read_bytes())
    folder = default_fmu_dir().parent / "daqp" / digest.hexdigest()[:16]
    objects = [folder / f"{s.stem}.o" for s in sources]
    if all(o.is_file() for o in objects):
        return objects
    folder.mkdir(parents=True, exist_ok=True)
    include = f"-I{export.dir / 'daqp' / 'include'}"
    for source, obj in zip(sources, objects, strict=True):
        partial = obj.with_name(f".{obj.name}.{os.getpid()}.partial")
        _run([*compiler, *flags, include, "-c", str(export.dir / source), "-o", str(partial)], f"DAQP ({source.name})")
        os.replace(partial, obj)
    return objects


class CStep:
    """The exported step, compiled and created (``eompc_create``); ``close()`` frees it."""

    def __init__(self, export: CExport, flags: Sequence[str] = CFLAGS) -> None:
        self.export = export
        with tempfile.TemporaryDirectory(prefix="eompc-") as work:
            path = compile_library(export, Path(work) / "libeompc.so", flags)
            self._lib = ctypes.CDLL(str(path))  # loaded: the file may go
        lib = self._lib
        self._out_type = _output_type(export)
        pointer = ctypes.POINTER(ctypes.c_double)
        lib.eompc_create.restype = ctypes.c_void_p
        lib.eompc_destroy.argtypes = [ctypes.c_void_p]
        lib.eompc_memory_bytes.restype = ctypes.c_size_t
        lib.eompc_reset.argtypes = [ctypes.c_void_p, pointer]
        lib.eompc_step.argtypes = [ctypes.c_void_p, pointer, pointer, ctypes.c_int, ctypes.POINTER(self._out_type)]
        lib.eompc_plan.argtypes = [ctypes.c_void_p, pointer, pointer]
        lib.eompc_status_text.restype = ctypes.c_char_p
        self._ctrl = lib.eompc_create()
        if not self._ctrl:
            raise FailureError(f"eompc_create failed for the export in {export.dir} (a QP could not be set up)")
        self._out = self._out_type()
        self._y = np.zeros(export.p)
        self._r = np.zeros(export.p)

    @property
    def memory_bytes(self) -> int:
        return int(self._lib.eompc_memory_bytes())

    def status_text(self, status: int) -> str:
        return str(self._lib.eompc_status_text(status).decode())

    def reset(self, y0: ArrayLike) -> int:
        y = np.ascontiguousarray(np.atleast_1d(np.asarray(y0, dtype=float)))
        return int(self._lib.eompc_reset(self._ctrl, y.ctypes.data_as(ctypes.POINTER(ctypes.c_double))))

    def step(self, y: ArrayLike, y_ref: ArrayLike, k_star: int) -> CStepResult:
        self._y[:] = y
        self._r[:] = y_ref
        pointer = ctypes.POINTER(ctypes.c_double)
        out = self._out
        status = self._lib.eompc_step(
            self._ctrl, self._y.ctypes.data_as(pointer), self._r.ctypes.data_as(pointer), int(k_star), ctypes.byref(out)
        )
        e = self.export
        return CStepResult(
            u=np.array(out.u[: e.m]),
            n=int(out.n),
            k_star=int(out.k_star),
            status=int(status),
            qps=int(out.qps),
            iterations=int(out.iterations),
            x_hat=np.array(out.x_hat[: e.n]),
            d_hat=np.array(out.d_hat[: e.nd]),
            u_ref=np.array(out.u_ref[: e.m]),
        )

    def plan(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(u_plan (N_max, m), y_plan (N_max + 1, p)) of the last step."""
        e = self.export
        u_plan, y_plan = np.zeros(e.n_max * e.m), np.zeros((e.n_max + 1) * e.p)
        pointer = ctypes.POINTER(ctypes.c_double)
        self._lib.eompc_plan(self._ctrl, u_plan.ctypes.data_as(pointer), y_plan.ctypes.data_as(pointer))
        return u_plan.reshape(e.n_max, e.m), y_plan.reshape(e.n_max + 1, e.p)

    def close(self) -> None:
        if self._ctrl:
            self._lib.eompc_destroy(self._ctrl)
            self._ctrl = None

    def __enter__(self) -> CStep:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def memory_bytes(export: CExport) -> int:
    """eompc_memory_bytes() of the compiled export."""
    with CStep(export) as step:
        return step.memory_bytes
