"""`cosim compare`: the three controllers on one scenario, as the paper's Table I and Fig. 4-6."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from cosim.master import RunResult, run
from cosim.scenario import KINDS, Scenario


@dataclass(frozen=True)
class Comparison:
    runs: list[RunResult]
    figures: list[Path]
    out: Path


def default_out(scenario: Scenario) -> Path:
    return Path(scenario.logs.dir) / f"compare-{scenario.name}-{datetime.now():%Y%m%d-%H%M%S}"


def compare(scenario: Scenario, *, out: Path | None = None, logs: bool = True, progress=None) -> Comparison:
    """Run every controller on `scenario`; write figures (and logs) into `out`."""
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
    return Comparison(runs, figures, out)
