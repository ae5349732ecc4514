"""The co-simulation commands: `cosim run`, `cosim compare`, `cosim sweep`."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import click

from cosim import interrupts
from cosim.actuation import MAX_DELAY
from cosim.cli.common import UsageFailure, load_scenario, progress_bar, progress_enabled
from cosim.outputs import check_run_logs, log_out, writable_folder
from cosim.scenario import KINDS, Scenario

if TYPE_CHECKING:
    from cosim.recorders.live import LiveViewer


def announce_build(scenario: Scenario, fmu: Path | None = None) -> None:
    """Build the scenario's built-in FMU if it must be, saying so on stderr (it takes a few seconds)."""
    if fmu is None and scenario.builtin_plant is not None:
        import models

        models.ensure_fmu(
            scenario.builtin_plant, scenario.plant.fmi_version, announce=lambda line: click.echo(line, err=True)
        )


@contextmanager
def live_viewer(live: bool) -> Iterator[LiveViewer | None]:
    """The live viewer of `--live` (None without), its address told on stderr; stopped on the way out."""
    if not live:
        yield None
        return
    from cosim.recorders.live import LiveViewer

    with LiveViewer.start() as viewer:
        if viewer.url is not None:
            click.echo(f"Live viewer at {viewer.url} (127.0.0.1 only)", err=True)
        else:
            click.echo(f"Live viewer: the Rerun window (streaming on 127.0.0.1:{viewer.grpc_port})", err=True)
        yield viewer
        click.echo("Stopping the live viewer", err=True)


def linger(viewer: LiveViewer, seconds: float | None) -> None:
    """Keep the live viewer after the run: `seconds`, or until Ctrl-C or its window is closed."""
    until = "Ctrl-C" if seconds is None else f"{seconds:g} s or Ctrl-C"
    closing = "" if viewer.mode == "web" else " or the window closed"
    click.echo(f"Run done; the live viewer stays open until {until}{closing}", err=True)
    viewer.wait(seconds)


@click.command()
@click.argument("scenario", default="motor", metavar="[SCENARIO]")
@click.option("--controller", "kind", type=click.Choice(KINDS), help="Controller (default: the scenario's).")
@click.option("--fmu", type=click.Path(path_type=Path), help="Use this FMU as the plant.")
@click.option(
    "--controller-fmu",
    type=click.Path(path_type=Path),
    metavar="CTRL.fmu",
    help="Step this controller FMU (from `cosim export`) instead of the Python controller.",
)
@click.option("--input", "input_name", metavar="NAME", help="FMU variable of the motor current [A].")
@click.option("--output", "output_name", metavar="NAME", help="FMU variable of the measured position [m].")
@click.option("--velocity", "velocity_name", metavar="NAME", help="FMU velocity output to log [m/s] (optional).")
@click.option(
    "--disturbance",
    "disturbance_name",
    metavar="NAME",
    help="FMU output of the acting disturbance to log [A] (optional).",
)
@click.option(
    "--model",
    "model_file",
    type=click.Path(path_type=Path),
    help="Controller model file ([model] dt, A, B, C), e.g. from `cosim identify`.",
)
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a scenario key (repeatable).")
@click.option("--out", type=click.Path(), help="Log file stem, or folder if it exists or ends in / (default: logs/).")
@click.option("--no-logs", is_flag=True, help="Write no .rrd/.mcap/.json logs.")
@click.option("--json", "json_out", is_flag=True, help="Print the run summary as one JSON object.")
@click.option(
    "--live",
    is_flag=True,
    help="Watch the run in a Rerun viewer as it goes (native with a display, else web on 127.0.0.1).",
)
@click.option(
    "--live-linger",
    type=click.FloatRange(min=0),
    metavar="SECONDS",
    help="With --live: close the viewer this long after the run (default: at Ctrl-C).",
)
@click.option(
    "--realtime",
    type=click.FloatRange(min=0, min_open=True),
    is_flag=False,
    flag_value=1.0,
    metavar="[FACTOR]",
    help="Pace the loop at real time, or FACTOR times it (2: twice as fast); counts deadline misses.",
)
@click.option(
    "--actuation-delay",
    type=click.IntRange(0, MAX_DELAY),
    default=0,
    metavar="SAMPLES",
    help="Apply each computed current SAMPLES samples late (1: the loop of a parallel master, as libcosim).",
)
def run(
    scenario: str,
    kind: str | None,
    fmu: Path | None,
    controller_fmu: Path | None,
    input_name: str | None,
    output_name: str | None,
    velocity_name: str | None,
    disturbance_name: str | None,
    model_file: Path | None,
    sets: tuple[str, ...],
    out: str | None,
    no_logs: bool,
    json_out: bool,
    live: bool,
    live_linger: float | None,
    realtime: float | None,
    actuation_delay: int,
) -> None:
    """Run one co-simulation of SCENARIO (a built-in name or a TOML file; default: motor).

    With --fmu the scenario's plant parameters are dropped (they belong to its own plant); set the
    new FMU's with --set plant.parameters.NAME=VALUE. With --input/--output the FMU's variables are
    mapped by name: only those two are required; velocity and disturbance are logged when named.

    \b
    Examples:
      cosim run
      cosim run paper --controller eompc
      cosim run motor --set moves.0.motion_time=0.3 --json
      cosim run --fmu axis.fmu --input i_q --output x_load --model axis.toml
      cosim run my.toml --out logs/trial1
      cosim run paper --live --realtime   # watch it at real time
      cosim run paper --controller-fmu export/paper_offset-free-eompc.fmu
    """
    with interrupts.after_imports():
        from cosim.fmu import map_variables
        from cosim.master import run as run_scenario

    s = map_variables(
        load_scenario(scenario, sets, model_file, fmu),
        input=input_name,
        position=output_name,
        velocity=velocity_name,
        disturbance=disturbance_name,
    )
    if live_linger is not None and not live:
        raise UsageFailure("--live-linger: expected --live with it")
    out_path = log_out(out)
    if not no_logs and (s.logs.rrd or s.logs.mcap):
        check_run_logs(s, kind, out_path)
    announce_build(s, fmu)
    with live_viewer(live) as viewer:
        logs, out_path = log_kinds(s, no_logs, viewer, out_path)
        with progress_bar(f"{s.name} / {kind or s.controller.kind}", progress_enabled(json_out)) as progress:
            result = run_scenario(
                s,
                kind=kind,
                fmu=fmu,
                logs=logs,
                out=out_path,
                progress=progress,
                realtime=realtime,
                isolated=True,
                controller_fmu=controller_fmu,
                actuation_delay=actuation_delay,
            )
        summary = replace(result.summary, logs={k: None for k in result.summary.logs}) if no_logs else result.summary
        if json_out:
            click.echo(summary.to_json(indent=None))
        else:
            from cosim.report import print_run

            print_run(summary)
        if viewer is not None:
            linger(viewer, live_linger)


def log_kinds(
    s: Scenario, no_logs: bool, viewer: LiveViewer | None, out: Path | None
) -> tuple[list[str] | None, Path | None]:
    """The recorders of a run (None: the scenario's) and its `out`: with a live viewer, "live" too,
    and with --no-logs the summary file that every logged run writes goes to the viewer's folder."""
    if viewer is None:
        return ([] if no_logs else None), out
    if no_logs:
        return ["live"], viewer.folder / "run"
    return [*(k for k in ("rrd", "mcap") if getattr(s.logs, k)), "live"], out


@click.command()
@click.argument("scenario", default="paper", metavar="[SCENARIO]")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a scenario key (repeatable).")
@click.option("--out", type=click.Path(path_type=Path), help="Folder for figures and logs (default: logs/compare-...).")
@click.option("--no-logs", is_flag=True, help="Write figures only, no .rrd/.mcap logs.")
@click.option(
    "--json",
    "json_out",
    is_flag=True,
    help='Print {"runs": [...], "published": {...} or null (not the linear motor)} as JSON.',
)
def compare(scenario: str, sets: tuple[str, ...], out: Path | None, no_logs: bool, json_out: bool) -> None:
    """Run the three controllers on SCENARIO (default: paper): Table I and Fig. 4-6.

    The published figures of Table I are shown next to the runs on the paper's linear motor only.

    \b
    Examples:
      cosim compare
      cosim compare motor --out logs/motor-comparison
      cosim compare --json
    """
    with interrupts.after_imports():
        from cosim.compare import compare as run_compare

    s = load_scenario(scenario, sets)
    writable_folder(out if out is not None else Path(s.logs.dir), "--out" if out is not None else "logs.dir")
    announce_build(s)
    with progress_bar(f"compare {s.name}", progress_enabled(json_out)) as progress:
        result = run_compare(s, out=out, logs=not no_logs, progress=progress)
    if json_out:
        click.echo(json.dumps(result.to_dict(), allow_nan=False))
    else:
        from cosim.report import print_comparison

        print_comparison(result)


@click.command()
@click.argument("scenario", default="paper", metavar="[SCENARIO]")
@click.option(
    "--vary",
    multiple=True,
    required=True,
    metavar="KEY=VALUES",
    help="A grid axis: KEY=start:stop:step or KEY=v1,v2,... (repeatable).",
)
@click.option("--seeds", type=click.IntRange(min=1), help="Noise seeds 1..K for every grid point.")
@click.option(
    "--controller",
    "controllers",
    multiple=True,
    type=click.Choice(KINDS),
    help="Controller(s) to run (repeatable; default: the scenario's).",
)
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a scenario key in every run.")
@click.option("--workers", type=click.IntRange(min=1), help="Local worker processes (default: one per core).")
@click.option("--scheduler", metavar="ADDRESS", help="Run on a Dask distributed cluster, e.g. tcp://10.0.0.5:8786.")
@click.option("--out", type=click.Path(path_type=Path), help="Output folder (default: logs/sweep-<scenario>).")
@click.option("--json", "json_out", is_flag=True, help="Print the result as one JSON object.")
def sweep(
    scenario: str,
    vary: tuple[str, ...],
    seeds: int | None,
    controllers: tuple[str, ...],
    sets: tuple[str, ...],
    workers: int | None,
    scheduler: str | None,
    out: Path | None,
    json_out: bool,
) -> None:
    """Run a grid of co-simulations: energy against motion time, robustness studies.

    Results go to OUT/results.csv as they arrive, with plots next to it; started again with the same
    OUT, the runs already there are skipped. A run that fails is recorded with its error, the others
    go on, and the sweep exits with code 1 saying how many failed.

    \b
    Examples:
      cosim sweep paper --vary moves.0.motion_time=0.15:1.0:0.05 --controller offset-free-eompc --controller eompc
      cosim sweep motor --vary plant.parameters.mass=4.5,5,5.5 --seeds 10 --workers 2
      cosim sweep paper --vary noise.std=0.5e-6,2e-6 --scheduler tcp://127.0.0.1:8786
    """
    with interrupts.after_imports():
        from cosim.sweep import RunsFailed
        from cosim.sweep import sweep as run_sweep

    announce_build(load_scenario(scenario, sets))  # the base scenario's plant (the workers would build it quietly)
    with progress_bar("sweep", progress_enabled(json_out), failures=True) as update:
        result = run_sweep(
            scenario,
            list(vary),
            seeds=seeds,
            controllers=list(controllers) or None,
            overrides=list(sets),
            workers=workers,
            scheduler=scheduler,
            out=out or Path("logs") / f"sweep-{Path(scenario).stem}",
            progress=None if update is None else lambda done, failed, total: update(done, total, failed),
        )
    if json_out:
        click.echo(json.dumps(result.to_dict(), default=str))
    else:
        click.echo(
            f"{len(result.rows)} runs in {result.table}: {result.executed} done now, "
            f"{result.skipped} already there, {result.failed} failed"
        )
        for path in result.figures:
            click.echo(f"figure: {path}")
    if result.failed:
        raise RunsFailed(f"{result.failed} of {len(result.rows)} runs failed (see the error column of {result.table})")
