"""PNG figures like the paper's Fig. 4 (motion time, positions, currents, output error), Fig. 5
(estimated disturbance) and Fig. 6 (its detail at the target). Matplotlib without a display."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure  # no pyplot: no global backend switched, no display needed

if TYPE_CHECKING:
    from cosim.master import RunResult
    from cosim.scenario import Scenario

STYLE: dict[str, dict[str, Any]] = {  # the paper's line styles
    "offset-free-eompc": dict(color="tab:blue", linestyle="-", label="offset-free EOMPC"),
    "eompc": dict(color="tab:green", linestyle="--", label="EOMPC"),
    "offset-free-mpc": dict(color="tab:red", linestyle="-.", label="offset-free MPC"),
}


def write_figures(runs: Sequence[RunResult], scenario: Scenario, out: Path) -> list[Path]:
    """Fig. 4 of the runs, and Fig. 5 and 6 when a run estimated the disturbance; the PNG files in `out`."""
    out.mkdir(parents=True, exist_ok=True)
    bounds = sorted(
        {
            (
                scenario.controller_for(r.summary.controller).settings.u_min,
                scenario.controller_for(r.summary.controller).settings.u_max,
            )
            for r in runs
        }
    )
    paths = [_fig4(runs, out / "fig4-motion.png", bounds, position_label(scenario))]
    with_estimate = [r for r in runs if np.isfinite(r.arrays["disturbance_estimate"]).any()]
    if with_estimate:
        arrival = max((m.time + m.motion_time for m in scenario.moves), default=0.0)
        paths.append(_fig_disturbance(with_estimate, out / "fig5-disturbance.png", None))
        paths.append(_fig_disturbance(with_estimate, out / "fig6-disturbance-detail.png", arrival - 0.1))
    return paths


# What the position output of each built-in plant measures.
_MEASURED = {"linear_motor": "carriage position", "flexible_axis": "load position"}


def position_label(scenario: Scenario) -> str:
    """What the plotted position is: named for a built-in plant, else by its FMU variable."""
    known = _MEASURED.get(scenario.builtin_plant or "")
    return known or f"position ({scenario.plant.variables.position})"


def fig4(runs: Sequence[RunResult], bounds: list[tuple[float, float]], position: str) -> Figure:
    """Fig. 4 of the runs; `position` names what the position panel shows (`position_label`)."""
    fig = Figure(figsize=(8, 9.5), constrained_layout=True)
    ax = fig.subplots(4, 1, sharex=True)
    a0 = runs[0].arrays
    ax[0].step(a0["t"], a0["k_star"] * runs[0].summary.dt, where="post", color="k")
    ax[0].set_ylabel("motion time\nremaining [s]")
    ax[0].set_title("(a) requested motion time", loc="left", fontsize=9)
    ax[1].plot(a0["t"], a0["position_ref"], ":", color="k", label="reference")
    for r in runs:
        a, st = r.arrays, STYLE[r.summary.controller]
        ax[1].plot(a["t"], a["position_true"], **st)
        ax[2].step(a["t"], a["current"], where="post", **st)
        ax[3].plot(a["t"], (a["position_ref"] - a["position_true"]) * 1e3, **st)
    ax[1].set_ylabel("position [m]")
    ax[1].set_title(f"(b) {position}", loc="left", fontsize=9)
    ax[1].legend(fontsize=8, loc="lower right")
    for u_min, u_max in bounds:
        ax[2].axhline(u_min, color="0.6", lw=0.8)
        ax[2].axhline(u_max, color="0.6", lw=0.8)
    ax[2].set_ylabel("current [A]")
    ax[2].set_title("(c) current (bounds in grey)", loc="left", fontsize=9)
    ax[3].set_yscale("symlog", linthresh=1e-3)
    ax[3].set_ylabel("output error [mm]\n(symlog, linear below 1 um)")
    ax[3].set_title("(d) output error, reference minus true position", loc="left", fontsize=9)
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def _fig4(runs: Sequence[RunResult], path: Path, bounds: list[tuple[float, float]], position: str) -> Path:
    fig4(runs, bounds, position).savefig(path, dpi=110)
    return path


def _fig_disturbance(runs: Sequence[RunResult], path: Path, t_from: float | None) -> Path:
    fig = Figure(figsize=(8, 3.8), constrained_layout=True)
    ax = fig.subplots()

    def shown(a: dict[str, np.ndarray]) -> np.ndarray:
        return np.ones_like(a["t"], bool) if t_from is None else a["t"] >= t_from

    a0 = runs[0].arrays
    if np.isfinite(a0["disturbance_acting"]).any():
        ax.step(
            a0["t"][shown(a0)],
            a0["disturbance_acting"][shown(a0)],
            where="post",
            color="0.5",
            lw=1,
            label=f"acting ({STYLE[runs[0].summary.controller]['label']} run)",
        )
    for r in runs:
        a = r.arrays
        ax.plot(a["t"][shown(a)], a["disturbance_estimate"][shown(a)], **STYLE[r.summary.controller])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("disturbance [A]")
    title = "Estimated disturbance" if t_from is None else "Estimated disturbance at the target (detail)"
    ax.set_title(title, loc="left", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    return path
