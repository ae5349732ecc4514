"""Human-readable reports of runs, comparisons and FMUs (rich tables on stdout)."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from rich.text import Text

from cosim.summary import RunSummary

if TYPE_CHECKING:
    from cosim.compare import Comparison
    from cosim.identify import Identification


def _console() -> Console:
    """Stdout; piped output gets 120 columns rather than rich's 80 (unless COLUMNS says otherwise)."""
    wide = sys.stdout.isatty() or "COLUMNS" in os.environ
    return Console() if wide else Console(width=120)


def _um(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e6:.3g} um" if abs(x) < 1e-3 else f"{x * 1e3:.3g} mm"


def _s(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f} s"


def _us(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e6:.0f} us"


def _amperes(x: float | None, controller: str) -> str:
    if x is None or not np.isfinite(x):
        return f"none ({controller} has no disturbance estimate)"
    return f"{x:.4f} A"


def print_run(s: RunSummary, console: Console | None = None) -> None:
    console = console or _console()
    console.print(Text(f"{s.scenario} / {s.controller}"))  # a title of its own: rich pads a table's
    table = Table(show_header=False)
    table.add_column("figure")
    table.add_column("value", justify="right")
    rows: list[tuple[str, str]] = [
        ("plant FMU", s.fmu),
        *((("controller FMU", s.controller_fmu),) if s.controller_fmu else ()),
        *((("actuation delay", f"{s.actuation_delay} samples"),) if s.actuation_delay else ()),
        *((("servo hold before t = 0", _hold(s)),) if s.settle_before_s else ()),
        ("energy sum u^2", f"{s.energy_A2:.2f} A^2"),
        ("RMS error, last window (measured / true)", f"{_um(s.rms_error_m)} / {_um(s.rms_error_true_m)}"),
        ("max |u|", f"{s.max_abs_current_A:.3f} A"),
    ]
    for i, m in enumerate(s.moves):
        label = f"move {i + 1}: {m.target_m:g} m at {m.request_time_s:g} s in {m.motion_time_s:g} s"
        rows.append((label, ""))
        rows.append(("  error at requested arrival", _um(m.error_at_arrival_m)))
        rows.append(("  settling time", _s(m.settling_time_s)))
        if m.planned_motion_time_s is not None:
            note = " (time-optimal: requested time too short)" if m.time_optimal else ""
            rows.append(("  motion time achieved", _s(m.planned_motion_time_s) + note))
    if s.steps:
        rows.append(("final disturbance estimate", _amperes(s.final_disturbance_estimate_A, s.controller)))
    if s.final_disturbance_acting_A is not None:
        rows.append(("final disturbance acting", f"{s.final_disturbance_acting_A:.4f} A"))
    t = s.controller_time_s
    rows.append(("controller step median / p99 / max", f"{_us(t.median)} / {_us(t.p99)} / {_us(t.max)}"))
    rows.append(("QPs per step (mean / max)", f"{s.qps_per_step:.2f} / {s.max_qps_per_step}"))
    rows.append(("real-time factor", f"{s.real_time_factor:.0f}x"))
    if s.deadline_misses is not None:
        rows.append(("deadline misses (--realtime)", f"{s.deadline_misses} of {s.steps} samples"))
    for kind in ("rrd", "mcap", "summary"):
        if s.logs.get(kind):
            rows.append((f"log ({kind})", str(s.logs[kind])))
    for row in rows:
        table.add_row(*row)
    console.print(table)


def _hold(s: RunSummary) -> str:
    """The servo hold before t = 0: its length, how far it moved the carriage, the disturbance caught in
    its first sample and the estimate at its end."""
    if s.settle_motion_m is None:
        return f"{s.settle_before_s:g} s (no figures: the run stopped)"
    parts = [f"carriage moved {_um(s.settle_motion_m)}"]
    if s.settle_disturbance_caught_A is not None:
        parts.append(f"caught {s.settle_disturbance_caught_A:.3f} A")
    if s.settle_disturbance_estimate_A is not None:
        parts.append(f"d-hat {s.settle_disturbance_estimate_A:.4f} A at its end")
    return f"{s.settle_before_s:g} s ({', '.join(parts)})"


def print_comparison(result: Comparison, console: Console | None = None) -> None:
    """Table I of the runs; with the published figures (the paper's motor), those in brackets next to each."""
    console = console or _console()
    from rich import box

    published = result.published
    scenario = result.runs[0].summary.scenario
    title = (
        f"Table I on '{scenario}', published figures in [brackets]"
        if published is not None
        else f"The three controllers on '{scenario}'"
    )
    console.print(Text(title))
    table = Table(box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False)
    for col in ("controller", "energy [A^2]", "RMS error", "at arrival", "motion time", "max |u|"):
        table.add_column(col, justify="left" if col == "controller" else "right")
    for r in result.runs:
        s = r.summary
        p = (published or {}).get(s.controller, {})
        move = s.moves[0] if s.moves else None

        def cell(value: str, paper: str) -> str:
            return escape(value if published is None else f"{value} [{paper}]")

        table.add_row(
            s.controller,
            cell(f"{s.energy_A2:.1f}", p.get("energy_A2", "-")),
            cell(_um(s.rms_error_m), _um(p.get("rms_error_m"))),
            _um(move.error_at_arrival_m if move else None),
            cell(_motion(s), p.get("motion_time", "-")),
            f"{s.max_abs_current_A:.2f} A",
        )
    console.print(table)
    if published is None:
        console.print("(no published figures: Table I of the paper is for its linear motor)")
    _print_files(result, console)


def _motion(s: RunSummary) -> str:
    """The motion time column: guaranteed, or the time achieved when it became time-optimal."""
    move = s.moves[0] if s.moves else None
    if s.controller == "offset-free-mpc":
        return "approximate"
    if move is None or move.planned_motion_time_s is None:
        return "-"
    return "guaranteed" if not move.time_optimal else f"time-opt. {move.planned_motion_time_s:.2f} s"


def _print_files(result: Comparison, console: Console) -> None:
    for path in result.figures:
        console.print(f"figure: {path}")
    for r in result.runs:
        for kind in ("rrd", "mcap"):
            if r.summary.logs.get(kind):
                console.print(f"log ({r.summary.controller}, {kind}): {r.summary.logs[kind]}")


def print_fmu(path: Path, console: Console | None = None) -> None:
    from cosim.fmu import describe

    md = describe(path)
    console = console or _console()
    kinds = [k for k, v in (("co-simulation", md.coSimulation), ("model exchange", md.modelExchange)) if v]
    console.print(
        f"{Path(path).name}: FMI {md.fmiVersion}, {', '.join(kinds) or 'no interface'}; "
        f"model {md.modelName!r}, generated by {md.generationTool or 'unknown'}"
    )
    table = Table()
    for col in ("name", "causality", "variability", "type", "unit", "start", "description"):
        table.add_column(col)
    for v in md.modelVariables:
        table.add_row(*_variable_row(v))
    console.print(table)


def _variable_row(v: Any) -> tuple[str, ...]:
    from cosim.fmu import unit_of

    start = "" if v.start is None else str(v.start)
    return (v.name, v.causality or "", v.variability or "", v.type, unit_of(v) or "", start, v.description or "")


def print_identification(result: Identification, path: Path, console: Console | None = None) -> None:
    console = console or _console()
    console.print(Text(f"model of {Path(result.fmu).name}, order {result.order}"))
    table = Table(show_header=False)
    table.add_column("figure")
    table.add_column("value", justify="right")
    for i, p in enumerate(result.poles):
        z = f"{p.real:.6f}" + (f" {'+' if p.imag >= 0 else '-'} {abs(p.imag):.6f}j" if abs(p.imag) > 1e-12 else "")
        hz = abs(np.log(complex(p))) / (2 * np.pi * result.model.dt) if abs(p) > 0 else float("nan")
        table.add_row(f"pole {i + 1}", f"{z}  (|z| = {abs(p):.6f}, {hz:.2f} Hz)")
    unit = "m/s per A" if result.dc_gain_kind == "velocity" else "m per A"
    table.add_row(f"DC gain ({result.dc_gain_kind})", f"{result.dc_gain:.6g} {unit}")
    from cosim.identify_report import identification_rows

    for name, value in identification_rows(result):
        table.add_row(name, value)
    table.add_row("model file", str(path))
    console.print(table)
