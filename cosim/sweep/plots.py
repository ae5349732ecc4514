"""The figures of a sweep, next to its table: energy against motion time when the motion time is
varied, else the distributions of the RMS error and the energy per controller (a robustness study).
Matplotlib without pyplot (no global backend, no display), imported only when a figure is drawn.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cosim.sweep.grid import Axis

MOTION_TIME_KEY = "moves.0.motion_time"

Row = dict[str, Any]


def time_optimal_limit(rows: Sequence[Row]) -> dict[str, float]:
    """The shortest feasible motion time per controller, from the runs that became time-optimal: the
    motion time they achieved (the controller moved as fast as the current bound allows)."""
    limits: dict[str, list[float]] = {}
    for row in rows:
        if (
            row["status"] == "ok"
            and row.get("move0_time_optimal")
            and row.get("move0_planned_motion_time_s") is not None
        ):
            limits.setdefault(row["controller"], []).append(row["move0_planned_motion_time_s"])
    return {kind: min(values) for kind, values in limits.items()}


def write_figures(rows: Sequence[Row], axes: Sequence[Axis], out: Path) -> list[Path]:
    """The figure of the runs that succeeded, as a PNG file in `out`; its path (none without such runs)."""
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return []
    kinds = list(dict.fromkeys(r["controller"] for r in ok))
    if any(a.key == MOTION_TIME_KEY for a in axes):
        return [_energy_vs_motion_time(ok, kinds, out / "energy-vs-motion-time.png")]
    return [_robustness(ok, kinds, [a.key for a in axes], out / "robustness.png")]


def _style(kind: str) -> dict[str, Any]:
    from cosim.plots import STYLE

    return STYLE.get(kind, {"label": kind})


def _energy_vs_motion_time(ok: list[Row], kinds: list[str], path: Path) -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4.5), constrained_layout=True)
    ax = fig.subplots()
    limits = time_optimal_limit(ok)
    for kind in kinds:
        # one legend entry for the crosses, on the first controller that has a limit
        _plot_energy(ax, kind, [r for r in ok if r["controller"] == kind], kind == next(iter(limits), None))
    for i, limit in enumerate(sorted(set(limits.values()))):
        ax.axvline(limit, color="k", linestyle=":", linewidth=1)
        names = ", ".join(_style(k)["label"] for k, v in limits.items() if v == limit)
        ax.annotate(
            f"shortest feasible {limit:.3g} s ({names})",
            (limit, 1),
            xycoords=("data", "axes fraction"),
            xytext=(3, -12 - 11 * i),
            textcoords="offset points",
            fontsize=8,
        )
    ax.set_xlabel("requested motion time [s]")
    ax.set_ylabel("energy sum u^2 [A^2]")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    return path


def _plot_energy(ax: Any, kind: str, mine: list[Row], legend_crosses: bool) -> None:
    """The median energy per requested motion time of one controller; crosses on the runs that
    became time-optimal."""
    times = sorted({r[MOTION_TIME_KEY] for r in mine})
    medians = [statistics.median(r["energy_A2"] for r in mine if r[MOTION_TIME_KEY] == t) for t in times]
    ax.plot(times, medians, marker="o", markersize=4, **_style(kind))
    fast = [r for r in mine if r.get("move0_time_optimal")]
    if fast:
        ax.plot(
            [r[MOTION_TIME_KEY] for r in fast],
            [r["energy_A2"] for r in fast],
            "x",
            color="k",
            markersize=7,
            label="became time-optimal" if legend_crosses else None,
        )


def grid_points(ok: Sequence[Row], keys: Sequence[str]) -> list[tuple[Any, ...]]:
    """The distinct values of the varied `keys` among the rows, in the order they first appear."""
    return list(dict.fromkeys(_at(r, keys) for r in ok))


def point_label(point: tuple[Any, ...], keys: Sequence[str]) -> str:
    """The tick label of a grid point: its value (one key), else `key=value` for each key."""
    if len(keys) == 1:
        return f"{point[0]:g}" if isinstance(point[0], float) else str(point[0])
    return "\n".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in zip(keys, point, strict=True))


def robustness(ok: list[Row], kinds: list[str], keys: Sequence[str]) -> Any:
    """The distributions of the RMS error and the energy: one box per grid point (the varied values
    on the x axis) and controller (its colour)."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    points = grid_points(ok, keys)
    fig = Figure(figsize=(max(9.0, 1.2 * len(points) * len(kinds)), 4.5), constrained_layout=True)
    panels = fig.subplots(1, 2)
    width = 0.8 / len(kinds)
    for ax, column, label in (
        (panels[0], "rms_error_m", "RMS error [m]"),
        (panels[1], "energy_A2", "energy [A^2]"),
    ):
        for j, kind in enumerate(kinds):
            data = [
                [r[column] for r in ok if r["controller"] == kind and r[column] is not None and _at(r, keys) == p]
                for p in points
            ]
            colour = _style(kind).get("color", f"C{j}")
            ax.boxplot(
                data,
                positions=[i + (j - (len(kinds) - 1) / 2) * width for i in range(len(points))],
                widths=width * 0.9,
                patch_artist=True,
                boxprops={"facecolor": colour, "alpha": 0.5},
                medianprops={"color": "k"},
                manage_ticks=False,
            )
        ax.set_xticks(range(len(points)), [point_label(p, keys) for p in points])
        ax.set_xlabel(keys[0] if len(keys) == 1 else "grid point")
        ax.set_ylabel(label)
        ax.tick_params(axis="x", labelsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    panels[0].set_yscale("log")
    handles = [
        Patch(color=_style(k).get("color", f"C{j}"), alpha=0.5, label=_style(k)["label"]) for j, k in enumerate(kinds)
    ]
    panels[1].legend(handles=handles, fontsize=8)
    return fig


def _at(row: Row, keys: Sequence[str]) -> tuple[Any, ...]:
    return tuple(row.get(k) for k in keys)


def _robustness(ok: list[Row], kinds: list[str], keys: Sequence[str], path: Path) -> Path:
    robustness(ok, kinds, keys).savefig(path, dpi=120)
    return path
