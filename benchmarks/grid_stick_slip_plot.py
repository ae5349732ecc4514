"""The robustness grid of issue 11 as a table and a plot: benchmarks/grid_stick_slip.py over every case.

For each case (moves, motion times, mass, damping, Coulomb level, breakaway, cogging, pole pitch,
noise) the worst over noise seeds 1..S of the true RMS error over the last 0.5 s, |error| at the
requested arrival and the settling time inside 2 um after it, against the issue's targets. Writes
OUT/robustness.csv, OUT/robustness.md (the README's table) and OUT/robustness.png (the README's plot).

    python benchmarks/grid_stick_slip_plot.py [--seeds 10] [--out docs]
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from grid_stick_slip import FULL, LISTED, Worst, grid

NEVER = 3.0
"""Where "never settled" is drawn on the settling axis [s] (beyond the run's end)."""


def rows(results: dict[str, Worst]) -> list[dict[str, object]]:
    out = []
    for name, w in results.items():
        out.append(
            {
                "case": name,
                "rms_um": w.rms * 1e6,
                "rms_target_um": max(1.5, 3.0 * w.noise * 1e6),
                "arrival_um": w.arrival * 1e6,
                "settled_after_arrival_s": "never" if w.settle is None else round(w.settle, 3),
                "energy_A2": w.energy,
                "meets": w.ok(),
            }
        )
    return out


def write_table(table: list[dict[str, object]], seeds: int, path: Path) -> None:
    head = (
        f"| case (worst of {seeds} seeds) | true RMS [um] (target) | error at arrival [um] "
        "| settled after arrival [s] | energy [A^2] | meets |"
    )
    lines = [head, "| --- | --- | --- | --- | --- | --- |"]
    for r in table:
        settle = r["settled_after_arrival_s"]
        lines.append(
            f"| {r['case']} | {r['rms_um']:.2f} ({r['rms_target_um']:.1f}) | {r['arrival_um']:.1f} | "
            f"{settle if settle == 'never' else f'{settle:.2f}'} | {r['energy_A2']:.1f} | "
            f"{'yes' if r['meets'] else '**no**'} |"
        )
    path.write_text("\n".join(lines) + "\n")


def plot(table: list[dict[str, object]], seeds: int, path: Path) -> None:
    names = [str(r["case"]) for r in table][::-1]
    y = range(len(names))
    fig, axes = plt.subplots(1, 3, figsize=(13, 0.32 * len(names) + 1.6), sharey=True)
    panels = (
        (
            "true RMS, last 0.5 s [um]",
            [float(r["rms_um"]) for r in table],
            [float(r["rms_target_um"]) for r in table],
            True,
        ),
        ("|error| at the requested arrival [um]", [float(r["arrival_um"]) for r in table], [50.0] * len(table), True),
        (
            "settled in 2 um, after the arrival [s]",
            [NEVER if r["settled_after_arrival_s"] == "never" else float(r["settled_after_arrival_s"]) for r in table],
            [0.2] * len(table),
            False,
        ),
    )
    for ax, (title, values, targets, log) in zip(axes, panels, strict=True):
        values, targets = values[::-1], targets[::-1]
        colours = ["tab:green" if v <= t + 1e-12 else "tab:red" for v, t in zip(values, targets, strict=True)]
        ax.barh(list(y), [max(v, 1e-3) for v in values], color=colours)
        ax.step([*targets, targets[-1]], [i - 0.5 for i in range(len(targets) + 1)], where="post", color="k", lw=1)
        if log:
            ax.set_xscale("log")
        else:
            ax.set_xlim(0.0, NEVER * 1.05)
            ax.text(NEVER, len(names) - 0.5, "never", ha="right", va="bottom", fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(list(y), names, fontsize=8)
    fig.suptitle(f"Offset-free EOMPC on the stick-slip motor: worst of {seeds} noise seeds per case (black: target)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--out", type=Path, default=Path("docs"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    table = rows(grid({**LISTED, **FULL}, args.seeds))
    with (args.out / "robustness.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    write_table(table, args.seeds, args.out / "robustness.md")
    plot(table, args.seeds, args.out / "robustness.png")
    met = sum(bool(r["meets"]) for r in table)
    worst = max(table, key=lambda r: float(r["arrival_um"]))
    print(
        f"{met} of {len(table)} cases meet every target; worst arrival {worst['arrival_um']:.1f} um ({worst['case']})"
    )
    print(f"wrote {args.out / 'robustness.md'}, {args.out / 'robustness.png'}, {args.out / 'robustness.csv'}")
    assert all(math.isfinite(float(r["rms_um"])) for r in table)


if __name__ == "__main__":
    main()
