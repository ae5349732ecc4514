"""The exported C step (`cosim export`) against the Python controller it was generated from.

Every test replays the same inputs through both (the C step through the ctypes test binding): the
measured positions, set points and K* of closed-loop runs on the real plant FMUs, and synthetic
sequences that drive the controller into each fallback. Both must give the same N, K* and status at
every sample and currents within 1e-9 A.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

import controller as ctl
from cosim import master
from cosim import scenario as sc
from cosim.export.binding import CStep
from cosim.export.generate import CExport, ExportError, export_c
from models.build import find_compiler

CURRENT_TOL = 1e-9  # A
KINDS = ("offset-free-eompc", "eompc")
_EXPORTS: dict[tuple[str, str, tuple[str, ...]], CExport] = {}


@pytest.fixture(scope="module")
def export_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("exports")


def exported(name: str, kind: str, root: Path, overrides: tuple[str, ...] = ()) -> CExport:
    key = (name, kind, overrides)
    if key not in _EXPORTS or not _EXPORTS[key].dir.is_dir():
        folder = root / f"{name}-{kind}-{len(_EXPORTS)}"
        _EXPORTS[key] = export_c(sc.load(name, list(overrides)), kind, folder)
    return _EXPORTS[key]


def replay(scenario: sc.Scenario, kind: str, step: CStep, y: np.ndarray, y_ref: np.ndarray, k_star: np.ndarray) -> dict:
    """Both steps on the same inputs; returns the largest current difference and the statuses seen."""
    py = master.build_controller(scenario, kind)
    py.reset(y[:1])
    assert step.reset(y[:1]) == 0
    worst, statuses, mismatches = 0.0, set(), []
    for k in range(y.size):
        p = py.step(y[k : k + 1], ctl.Reference(y_ref[k : k + 1], int(k_star[k])))
        c = step.step(y[k : k + 1], y_ref[k : k + 1], int(k_star[k]))
        worst = max(worst, float(np.abs(p.u - c.u).max()))
        statuses.add(p.status)
        if (p.n, p.k_star, p.status) != (c.n, c.k_star, step.status_text(c.status)):
            mismatches.append((k, p.n, c.n, p.status, step.status_text(c.status)))
        d_hat = float(p.d_hat[0]) if p.d_hat.size else 0.0
        assert c.d_hat.size == p.d_hat.size and (not c.d_hat.size or abs(c.d_hat[0] - d_hat) < 1e-9)
        assert np.allclose(c.x_hat, p.x_hat, rtol=0.0, atol=1e-12) and abs(c.u_ref[0] - p.u_ref[0]) < CURRENT_TOL
    assert not mismatches, f"N/K*/status differ at {len(mismatches)} samples, first {mismatches[:3]}"
    return {"worst": worst, "statuses": statuses}


def closed_loop(scenario: sc.Scenario, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = master.run(scenario, kind=kind, logs=[]).arrays
    return a["position_measured"], a["position_ref"], a["k_star"].astype(int)


@pytest.mark.parametrize("name", ["paper", "motor", "flexible"])
@pytest.mark.parametrize("kind", KINDS)
def test_c_step_equals_python_over_closed_loop_runs(name: str, kind: str, export_dir: Path) -> None:
    """The nominal run, and a motion time below the limit (time-optimal, the current bound active)."""
    export = exported(name, kind, export_dir)
    with CStep(export) as step:
        for overrides in ([], ["moves.0.motion_time=0.2"]):
            scenario = sc.load(name, overrides=overrides)
            seen = replay(scenario, kind, step, *closed_loop(scenario, kind))
            assert seen["worst"] <= CURRENT_TOL
            assert "optimal" in seen["statuses"]
            if overrides:
                assert "time-optimal" in seen["statuses"]


DELAYED = ("controller.input_delay=1", "controller.by_kind.offset-free-eompc.n_min=6", "controller.adaptation=false")


@pytest.mark.parametrize(("name", "kind"), [("motor", "offset-free-eompc"), ("paper", "eompc")])
def test_c_step_equals_python_with_the_input_delay_modelled(name: str, kind: str, export_dir: Path) -> None:
    """input_delay = 1 (the controller of a libcosim system): the input in flight is a state, and the
    motor's friction acts through the disturbance state; a run with the current applied late."""
    scenario = sc.load(name, list(DELAYED))
    with CStep(exported(name, kind, export_dir, DELAYED)) as step:
        a = master.run(scenario, kind=kind, logs=[], actuation_delay=1).arrays
        seen = replay(scenario, kind, step, a["position_measured"], a["position_ref"], a["k_star"].astype(int))
        assert seen["worst"] <= CURRENT_TOL


SYNTHETIC = {  # name: (measured positions, set points), K* = 0 throughout
    "moving fast at the bound": (0.2 + 0.3 * 0.01 * np.arange(40), np.full(40, 0.25)),
    "set point outside the bounds": (np.full(30, 0.2), np.full(30, 0.3)),
    "a jump of the measurement": (np.r_[np.zeros(5), np.full(25, 0.05)], np.zeros(30)),
}


@pytest.mark.parametrize("kind", KINDS)
def test_c_step_equals_python_in_every_fallback(kind: str, export_dir: Path) -> None:
    scenario = sc.load("paper")
    statuses: set[str] = set()
    with CStep(exported("paper", kind, export_dir)) as step:
        for y, y_ref in SYNTHETIC.values():
            seen = replay(scenario, kind, step, y, y_ref, np.zeros(y.size, dtype=int))
            assert seen["worst"] <= CURRENT_TOL
            statuses |= seen["statuses"]
    expected = {"optimal", "time-optimal", "fallback: set point outside the output bounds, clipped to them"}
    expected.add("fallback: bounds cannot be met, least-overshoot plan at N_max")
    if kind == "offset-free-eompc":  # the disturbance estimate moves u_ref out of the bounds
        expected |= {
            "fallback: target outside bounds, least-violation plan",
            "fallback: no feasible N <= N_max, least-violation plan",
        }
    assert expected <= statuses


def test_plan_diagnostics_equal_python(export_dir: Path) -> None:
    """u_plan and y_plan of every sample within 1e-9 (the least-overshoot plan's tail, which only
    breaks ties after the peak, within 1e-6 m: that QP is weighted 1e-6 there)."""
    scenario = sc.load("motor")
    y, y_ref, k_star = closed_loop(scenario, "offset-free-eompc")
    runs = [(y, y_ref, k_star), (*SYNTHETIC["moving fast at the bound"], np.zeros(40, dtype=int))]
    with CStep(exported("motor", "offset-free-eompc", export_dir)) as step:
        for ys, refs, ks in runs:
            py = master.build_controller(scenario, "offset-free-eompc")
            py.reset(ys[:1])
            step.reset(ys[:1])
            for k in range(ys.size):
                p = py.step(ys[k : k + 1], ctl.Reference(refs[k : k + 1], int(ks[k])))
                step.step(ys[k : k + 1], refs[k : k + 1], int(ks[k]))
                u_plan, y_plan = step.plan()
                tol = 1e-6 if "overshoot" in p.status else 1e-9
                assert np.abs(u_plan - p.u_plan).max() <= tol and np.abs(y_plan - p.y_plan).max() <= tol


@pytest.mark.parametrize(
    ("y", "y_ref", "k_star"), [(math.nan, 0.2, 0), (0.0, math.inf, 0), (-math.inf, 0.0, 3), (0.0, 0.2, -1)]
)
def test_bad_input_is_an_error_status_and_changes_nothing(
    y: float, y_ref: float, k_star: int, export_dir: Path
) -> None:
    scenario = sc.load("paper")
    export = exported("paper", "offset-free-eompc", export_dir)
    with CStep(export) as step, CStep(export) as clean:
        for s in (step, clean):
            s.reset([0.0])
            s.step([0.0], [0.2], 60)
        assert step.step([y], [y_ref], k_star).status == -1  # EOMPC_ERROR_INPUT
        assert step.reset([math.nan]) == -1
        for k in range(20):
            a, b = step.step([1e-4 * k], [0.2], 59 - k), clean.step([1e-4 * k], [0.2], 59 - k)
            assert (a.u[0], a.n, a.status) == (b.u[0], b.n, b.status)
    del scenario


def test_memory_reported_is_what_create_allocates(export_dir: Path) -> None:
    """eompc_memory_bytes() against glibc's count of the bytes eompc_create allocated (mallinfo2),
    within 3 % (DAQP allocates a few of its buffers only when needed)."""
    libc = ctypes.CDLL(None)
    if not hasattr(libc, "mallinfo2"):
        pytest.skip("no mallinfo2 (not glibc >= 2.33)")

    class MallInfo2(ctypes.Structure):
        _fields_ = [
            (name, ctypes.c_size_t)
            for name in [
                "arena",
                "ordblks",
                "smblks",
                "hblks",
                "hblkhd",
                "usmblks",
                "fsmblks",
                "uordblks",
                "fordblks",
                "keepcost",
            ]
        ]

    libc.mallinfo2.restype = MallInfo2
    export = exported("flexible", "offset-free-eompc", export_dir)
    step = CStep(export)
    lib = step._lib
    before = libc.mallinfo2()
    ctrl = lib.eompc_create()
    after = libc.mallinfo2()
    lib.eompc_destroy(ctrl)
    allocated = (after.uordblks + after.hblkhd) - (before.uordblks + before.hblkhd)
    assert export.memory_bytes == step.memory_bytes > 1_000_000
    assert 0.97 <= allocated / export.memory_bytes <= 1.05, (allocated, export.memory_bytes)  # 0.995 measured
    step.close()


def test_tables_hold_the_exact_bits(export_dir: Path) -> None:
    export = exported("motor", "offset-free-eompc", export_dir)
    text = (export.dir / "eompc_data.c").read_text()
    body = re.search(r"eompc_estimate\[\d+\] = \{([^}]*)\}", text)
    assert body is not None
    values = np.array([float.fromhex(v.strip()) for v in body.group(1).split(",")])
    ctrl = master.build_controller(sc.load("motor"), "offset-free-eompc")
    assert np.array_equal(values, ctrl._estimate.ravel())


def test_offset_free_mpc_is_not_exported(tmp_path: Path) -> None:
    with pytest.raises(
        ExportError, match="expected one of offset-free-eompc, eompc to export but found 'offset-free-mpc'"
    ):
        export_c(sc.load("paper"), "offset-free-mpc", tmp_path)


ALLOCATION_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "eompc.h"
/* every malloc/calloc/realloc of the process is counted (ld --wrap) */
static long calls = 0;
void *__real_malloc(size_t), *__real_calloc(size_t, size_t), *__real_realloc(void *, size_t);
void *__wrap_malloc(size_t n) { ++calls; return __real_malloc(n); }
void *__wrap_calloc(size_t k, size_t n) { ++calls; return __real_calloc(k, n); }
void *__wrap_realloc(void *p, size_t n) { ++calls; return __real_realloc(p, n); }
int main(int argc, char **argv) {
    FILE *in = fopen(argv[1], "rb");
    double count, row[3];
    long k, created;
    eompc_output out;
    eompc_controller *c;
    int statuses = 0;
    if (in == NULL || fread(&count, sizeof(double), 1, in) != 1) return 2;
    c = eompc_create();
    if (c == NULL) return 1;
    created = calls;
    for (k = 0; k < (long)count; ++k) {
        if (fread(row, sizeof(double), 3, in) != 3) return 2;
        if (k == 0) eompc_reset(c, row);
        statuses |= 1 << eompc_step(c, &row[0], &row[1], (int)row[2], &out);
    }
    printf("%ld %ld %d\n", created, calls - created, statuses);
    eompc_destroy(c);
    return 0;
}
"""


def test_no_allocation_after_create(export_dir: Path, tmp_path: Path) -> None:
    """Linked with ld's --wrap, a driver counts every allocation: none in thousands of steps that go
    through the fast path, the DAQP probes and every fallback."""
    from cosim.export.binding import CFLAGS, daqp_objects
    from models.build import find_compiler

    export = exported("paper", "offset-free-eompc", export_dir)
    driver = tmp_path / "driver.c"
    driver.write_text(ALLOCATION_DRIVER)
    binary = tmp_path / "driver"
    wrap = "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc"
    command = [*find_compiler(), *CFLAGS, wrap, "-o", str(binary), str(driver)]
    command += [f"-I{export.dir / d}" for d in export.include_dirs]
    command += [str(export.dir / s) for s in export.sources if s.parts[0] != "daqp"]
    command += [str(o) for o in daqp_objects(export, find_compiler(), CFLAGS)] + ["-lm"]
    subprocess.run(command, check=True)
    scenario = sc.load("paper", overrides=["moves.0.motion_time=0.2"])
    y, y_ref, k_star = closed_loop(scenario, "offset-free-eompc")
    rows = [np.column_stack([y, y_ref, k_star])]
    rows += [np.column_stack([ys, refs, np.zeros(ys.size)]) for ys, refs in SYNTHETIC.values()]
    table = np.vstack(rows * 10)
    inputs = tmp_path / "inputs.bin"
    np.concatenate([[float(len(table))], table.ravel()]).astype(np.float64).tofile(inputs)
    done = subprocess.run([str(binary), str(inputs)], check=True, capture_output=True, text=True)
    at_create, after, statuses = (int(v) for v in done.stdout.split())
    assert at_create > 100 and after == 0
    assert statuses & 0b111111 == 0b111111  # optimal, time-optimal, clipped, target, infeasible, overshoot seen
    assert len(table) > 3000


@pytest.mark.parametrize("name", ["paper", "motor", "flexible"])
@pytest.mark.parametrize("kind", KINDS)
def test_the_step_compiles_without_a_warning(name: str, kind: str, export_dir: Path) -> None:
    """-Wall -Wextra -Werror (and -pedantic) on eompc.c with this export's settings: a feature that
    an export leaves off (friction, adaptation) leaves no unused code behind."""
    export = exported(name, kind, export_dir)
    command = [*find_compiler(), "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-c", "-o", os.devnull]
    command += [f"-I{export.dir / d}" for d in export.include_dirs] + [str(export.dir / "eompc.c")]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
