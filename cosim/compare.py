"""`cosim compare`: the three controllers on one scenario, as the paper's Table I and Fig. 4-6."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from cosim.master import Progress, RunResult, run
from cosim.scenario import KINDS, Scenario

PUBLISHED: dict[str, dict[str, Any]] = {
    "offset-free-eompc": {"energy_A2": 122.52, "rms_error_m": 1e-6, "motion_time": "guaranteed"},
    "eompc": {"energy_A2": 139.04, "rms_error_m": 1e-3, "motion_time": "guaranteed"},
    "offset-free-mpc": {"energy_A2": 200.81, "rms_error_m": 1e-6, "motion_time": "approximate"},
}
"""Table I of the paper, as published (docs/conventions.md §1): figures of the paper's linear motor."""


@dataclass(frozen=True)
class Comparison:
    runs: list[RunResult]
    figures: list[Path]
    out: Path
    published: dict[str, dict[str, Any]] | None = None  # Table I, when the plant is the paper's motor

    def to_dict(self) -> dict[str, Any]:
        """The runs' summaries, Table I (or None) and the figures' paths, as JSON-ready data."""
        return {
            "runs": [r.summary.to_dict() for r in self.runs],
            "published": self.published,
            "figures": [str(p) for p in self.figures],
        }


def published_figures(scenario: Scenario) -> dict[str, dict[str, Any]] | None:
    """Table I when `scenario` runs the paper's plant (the built-in linear motor), else None."""
    return PUBLISHED if scenario.builtin_plant == "linear_motor" else None


def default_out(scenario: Scenario) -> Path:
    return Path(scenario.logs.dir) / f"compare-{scenario.name}-{datetime.now():%Y%m%d-%H%M%S}"


def compare(
    scenario: Scenario, *, out: Path | None = None, logs: bool = True, progress: Progress | None = None
) -> Comparison:
    """Run every controller on `scenario`; write figures (and logs) into `out`. `progress(done, total)`
    counts the samples of all three runs."""
    from cosim.plots import write_figures

    out = Path(out) if out is not None else default_out(scenario)
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for i, kind in enumerate(KINDS):
        step_progress = None
        if progress is not None:

            def step_progress(done: int, total: int, i: int = i) -> None:
                progress(i * total + done, len(KINDS) * total)

        runs.append(
            run(
                scenario,
                kind=kind,
                logs=None if logs else [],
                out=out / f"{scenario.name}-{kind}",
                progress=step_progress,
            )
        )
    figures = write_figures(runs, scenario, out)
    return Comparison(runs, figures, out, published_figures(scenario))
