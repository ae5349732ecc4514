"""The `cosim` command line: a thin layer that parses, calls one library function, and reports.

Errors are one line `Error: ...` on stderr: exit code 2 for bad input (usage, scenario, FMU file),
1 for a run that fails. `--debug` shows the traceback instead.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import click

from cosim.errors import EXIT_BAD_INPUT, EXIT_FAILED, CosimError, InputError
from cosim.scenario import KINDS

# Table I of the paper, as published (SPEC section 1).
PUBLISHED = {
    "offset-free-eompc": {"energy_A2": 122.52, "rms_error_m": 1e-6, "motion_time": "guaranteed"},
    "eompc": {"energy_A2": 139.04, "rms_error_m": 1e-3, "motion_time": "guaranteed"},
    "offset-free-mpc": {"energy_A2": 200.81, "rms_error_m": 1e-6, "motion_time": "approximately"},
}


class UsageFailure(InputError):
    """Bad input from the user: exit code 2."""


def _version() -> str:
    try:
        return version("offset-free-eompc")
    except PackageNotFoundError:
        return "unknown"


def _classify(exc: BaseException) -> int | None:
    """Exit code for a project error, None for anything else (a bug: show it)."""
    from controller import ControllerError
    from models import BuildError

    if isinstance(exc, CosimError):
        return exc.exit_code
    if isinstance(exc, (ControllerError, click.UsageError)):
        return EXIT_BAD_INPUT
    if isinstance(exc, BuildError):
        return EXIT_FAILED
    return None


class _Group(click.Group):
    """Turns project errors into one line on stderr and an exit code, instead of a traceback."""

    def main(self, args=None, prog_name=None, **kwargs):  # noqa: D401 - click's signature
        debug = "--debug" in (sys.argv[1:] if args is None else args)
        try:
            return super().main(args=args, prog_name=prog_name, standalone_mode=False, **kwargs)
        except click.exceptions.Exit as exc:
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("Error: interrupted", err=True)
            sys.exit(1)
        except click.ClickException as exc:
            click.echo(f"Error: {exc.format_message()}", err=True)
            sys.exit(2 if isinstance(exc, click.UsageError) else exc.exit_code)
        except Exception as exc:
            code = _classify(exc)
            if code is None or debug:
                raise
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            click.echo(f"Error: {message}", err=True)
            logs = getattr(getattr(exc, "summary", None), "logs", None)
            if logs and any(logs.values()):
                kept = ", ".join(p for p in logs.values() if p)
                click.echo(f"Logs up to the failure: {kept}", err=True)
            sys.exit(code)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(_version(), "--version", prog_name="cosim")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def cli(debug: bool) -> None:
    """Offset-free energy-optimal MPC, co-simulated against plant FMUs.

    \b
    Examples:
      cosim run                       # the built-in 'motor' scenario, offset-free EOMPC
      cosim compare                   # Table I and Fig. 4-6 of the paper
      cosim scenario show paper > my.toml
    """


def _progress_enabled(json_out: bool) -> bool:
    return not json_out and sys.stderr.isatty() or os.environ.get("COSIM_PROGRESS") == "1"


@contextmanager
def _progress(label: str, enabled: bool) -> Iterator:
    """A rich progress bar on stderr; yields a callback(done, total), or None when disabled."""
    if not enabled:
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>3.0f}%"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as bar:
        task = bar.add_task(label, total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


def _load(scenario: str, sets: tuple[str, ...], model_file: Path | None = None, fmu: Path | None = None):
    from cosim.scenario import load

    if model_file is not None and not Path(model_file).is_file():
        raise UsageFailure(f"model file {str(model_file)!r} does not exist")
    return load(scenario, list(sets), model_file=model_file, plant_fmu=fmu)


def _map_variables(s, input_name, output_name, velocity_name, disturbance_name):
    """The scenario with the FMU variables named on the command line; naming the input or the
    output maps a new FMU, whose optional outputs are then only those named too."""
    from dataclasses import replace

    if input_name is None and output_name is None and velocity_name is None and disturbance_name is None:
        return s
    v = s.plant.variables
    new_fmu = input_name is not None or output_name is not None
    variables = replace(
        v,
        input=input_name or v.input,
        position=output_name or v.position,
        velocity=velocity_name if velocity_name is not None else ("" if new_fmu else v.velocity),
        disturbance=disturbance_name if disturbance_name is not None else ("" if new_fmu else v.disturbance),
    )
    return replace(s, plant=replace(s.plant, variables=variables))


# --------------------------------------------------------------------------------------------------


@cli.command()
@click.argument("scenario", default="motor", metavar="[SCENARIO]")
@click.option("--controller", "kind", type=click.Choice(KINDS), help="Controller (default: the scenario's).")
@click.option("--fmu", type=click.Path(path_type=Path), help="Use this FMU as the plant.")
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
@click.option("--out", type=click.Path(path_type=Path), help="Log file stem or folder (default: logs/).")
@click.option("--no-logs", is_flag=True, help="Write no .rrd/.mcap/.json logs.")
@click.option("--json", "json_out", is_flag=True, help="Print the run summary as one JSON object.")
def run(
    scenario: str,
    kind: str | None,
    fmu: Path | None,
    input_name: str | None,
    output_name: str | None,
    velocity_name: str | None,
    disturbance_name: str | None,
    model_file: Path | None,
    sets: tuple[str, ...],
    out: Path | None,
    no_logs: bool,
    json_out: bool,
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
    """
    from cosim.master import run as run_scenario

    s = _load(scenario, sets, model_file, fmu)
    s = _map_variables(s, input_name, output_name, velocity_name, disturbance_name)
    with _progress(f"{s.name} / {kind or s.controller.kind}", _progress_enabled(json_out)) as progress:
        result = run_scenario(s, kind=kind, fmu=fmu, logs=[] if no_logs else None, out=out, progress=progress)
    if json_out:
        click.echo(result.summary.to_json(indent=None))
    else:
        from cosim.report import print_run

        print_run(result.summary)


@cli.command()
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
    from cosim.compare import compare as run_compare

    s = _load(scenario, sets)
    published = PUBLISHED if s.builtin_plant == "linear_motor" else None  # Table I is the paper's motor's
    with _progress(f"compare {s.name}", _progress_enabled(json_out)) as progress:
        result = run_compare(s, out=out, logs=not no_logs, progress=progress)
    if json_out:
        click.echo(
            json.dumps(
                {
                    "runs": [r.summary.to_dict() for r in result.runs],
                    "published": published,
                    "figures": [str(p) for p in result.figures],
                },
                allow_nan=False,
            )
        )
    else:
        from cosim.report import print_comparison

        print_comparison(result, published)


@cli.command()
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
    OUT, the runs already there are skipped. A run that fails is recorded with its error.

    \b
    Examples:
      cosim sweep paper --vary moves.0.motion_time=0.15:1.0:0.05 --controller offset-free-eompc --controller eompc
      cosim sweep motor --vary plant.parameters.mass=4.5,5,5.5 --seeds 10 --workers 2
      cosim sweep paper --vary noise.std=0.5e-6,2e-6 --scheduler tcp://127.0.0.1:8786
    """
    from cosim.sweep import sweep as run_sweep

    out = out or Path("logs") / f"sweep-{Path(scenario).stem}"
    with _sweep_progress(_progress_enabled(json_out)) as progress:
        result = run_sweep(
            scenario,
            list(vary),
            seeds=seeds,
            controllers=list(controllers) or None,
            overrides=list(sets),
            workers=workers,
            scheduler=scheduler,
            out=out,
            progress=progress,
        )
    if json_out:
        click.echo(
            json.dumps(
                {
                    "out": str(result.out),
                    "table": str(result.table),
                    "executed": result.executed,
                    "skipped": result.skipped,
                    "failed": result.failed,
                    "figures": [str(p) for p in result.figures],
                    "rows": result.rows,
                },
                default=str,
            )
        )
    else:
        click.echo(
            f"{len(result.rows)} runs in {result.table}: {result.executed} done now, "
            f"{result.skipped} already there, {result.failed} failed"
        )
        for path in result.figures:
            click.echo(f"figure: {path}")


@contextmanager
def _sweep_progress(enabled: bool) -> Iterator:
    """A progress bar with runs done, failed and time left; yields callback(done, failed, total)."""
    if not enabled:
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(
        TextColumn("sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[failed]} failed"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as bar:
        task = bar.add_task("sweep", total=None, failed=0)

        def update(done: int, failed: int, total: int) -> None:
            bar.update(task, completed=done, total=total, failed=failed)

        yield update


@cli.command()
@click.option("--out", type=click.Path(path_type=Path), help="Folder for the .fmu files (default: the user cache).")
def build(out: Path | None) -> None:
    """Build the plant FMUs (FMI 2.0 and 3.0) from their C sources.

    \b
    Example:
      cosim build --out build/fmus
    """
    import models

    for path in models.build_all(out):
        click.echo(str(path))


POOR_FIT_PERCENT = 90.0
"""Below this fit on validation data `cosim identify` warns that the model may not serve a controller
(the flexible axis with its friction on fits to about 60 %; the linear motor with its friction, 93 %)."""


@cli.command()
@click.argument("fmu", type=click.Path(path_type=Path))
@click.option("--input", "input_name", required=True, metavar="NAME", help="FMU variable of the current [A].")
@click.option("--output", "output_name", required=True, metavar="NAME", help="FMU variable of the position [m].")
@click.option("--order", type=click.IntRange(1, 12), default=2, show_default=True, help="Model order n.")
@click.option(
    "--sample-time",
    type=click.FloatRange(min=0, min_open=True),
    default=0.01,
    show_default=True,
    help="Sample time of the model [s].",
)
@click.option(
    "--set", "sets", multiple=True, metavar="NAME=VALUE", help="FMU parameter for the experiment (repeatable)."
)
@click.option("--integrator", is_flag=True, help="Fix one pole at z = 1 (an integrating axis).")
@click.option(
    "--amplitude", type=click.FloatRange(min=0, min_open=True), help="Excitation amplitude [A] (default 1.5)."
)
@click.option(
    "--clock",
    type=click.FloatRange(min=0, min_open=True),
    help="Shortest hold of the PRBS excitation [s] (default 0.1; shorter to excite a resonance).",
)
@click.option("--kp", type=float, help="Gain of the stabilising position feedback [A/m] (default 30).")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), help="Experiment length [s] (default 20).")
@click.option(
    "-o", "--out", type=click.Path(path_type=Path), help="Model file to write (default: <FMU name>.model.toml)."
)
@click.option("--json", "json_out", is_flag=True, help="Print poles, DC gain and fit as JSON.")
def identify(
    fmu: Path,
    input_name: str,
    output_name: str,
    order: int,
    sample_time: float,
    sets: tuple[str, ...],
    integrator: bool,
    amplitude: float | None,
    clock: float | None,
    kp: float | None,
    duration: float | None,
    out: Path | None,
    json_out: bool,
) -> None:
    """Identify a discrete model of FMU from an experiment on the FMU itself.

    The axis is excited around a stabilising position feedback, so that it stays inside its band;
    the model (current to position) is fitted on part of the data and checked on the rest.

    \b
    Examples:
      cosim identify axis.fmu --input i_q --output x_load --order 4 -o axis.toml
      cosim identify linear_motor.fmu --input u --output position --set friction_model=off
    """
    from cosim import identify as idm
    from cosim.fmu import Mapping

    parameters = _fmu_parameters(sets)
    with _progress("identifying", _progress_enabled(json_out)):
        result = idm.identify(
            fmu,
            Mapping(input_name, output_name, None, None),
            order=order,
            dt=sample_time,
            parameters=parameters,
            settings=_identify_settings(integrator, amplitude=amplitude, clock=clock, kp=kp, duration=duration),
        )
    path = idm.write_model(out or Path(f"{Path(fmu).stem}.model.toml"), result)
    if json_out:
        click.echo(
            json.dumps(
                {
                    "model": str(path),
                    "poles": [[p.real, p.imag] for p in result.poles],
                    "dc_gain": result.dc_gain,
                    "dc_gain_kind": result.dc_gain_kind,
                    "fit_percent": result.fit_percent,
                    "nrmse": result.nrmse,
                }
            )
        )
    else:
        from cosim.report import print_identification

        print_identification(result, path)
    if result.fit_percent < POOR_FIT_PERCENT:
        click.echo(
            f"Warning: the model fits the validation data to {result.fit_percent:.1f} % only: friction or "
            "another nonlinearity biases a linear fit; switch it off for the experiment if the FMU can "
            "(--set NAME=VALUE), or try other --amplitude and --clock",
            err=True,
        )


def _identify_settings(integrator: bool, **options: float | None):
    """IdentifySettings with the options given on the command line (None: the default)."""
    from cosim.identify import IdentifySettings

    return IdentifySettings(integrator=integrator, **{k: v for k, v in options.items() if v is not None})


def _fmu_parameters(sets: tuple[str, ...]) -> dict:
    """`NAME=VALUE` items as FMU parameters (values in TOML syntax; a bare word is a string)."""
    import tomllib

    parameters = {}
    for item in sets:
        name, sep, raw = item.partition("=")
        if not sep or not name.strip():
            raise UsageFailure(f"bad --set {item!r}: expected NAME=VALUE, for example friction_model=off")
        try:
            parameters[name.strip()] = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            parameters[name.strip()] = raw.strip()
    return parameters


@cli.command()
@click.argument("fmu", type=click.Path(path_type=Path))
def inspect(fmu: Path) -> None:
    """Show an FMU's FMI version, kinds and variables.

    \b
    Example:
      cosim inspect linear_motor.fmu
    """
    from cosim.report import print_fmu

    print_fmu(fmu)


@cli.command()
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--web", is_flag=True, help="Serve the web viewer on 127.0.0.1 instead of opening a window.")
@click.option(
    "--port", type=click.IntRange(1, 65535), default=9090, show_default=True, help="Web viewer port (with --web)."
)
def view(log: Path, web: bool, port: int) -> None:
    """Open a .rrd recording in the Rerun viewer (listening on localhost only).

    \b
    Examples:
      cosim view logs/motor-offset-free-eompc-20261213-101500-000.rrd
      cosim view run.rrd --web --port 9090
    """
    from cosim import viewer

    if not log.exists():
        raise UsageFailure(f"recording {str(log)!r} does not exist")
    if log.suffix != ".rrd":
        raise UsageFailure(f"{str(log)!r} is not a Rerun recording: expected a .rrd file")
    if web:
        viewer.serve_forever(log, port=port, echo=lambda line: click.echo(line, err=True))
    else:
        viewer.open_viewer(log)


@cli.group()
def scenario() -> None:
    """Built-in scenarios."""


@scenario.command("show")
@click.argument("name")
def scenario_show(name: str) -> None:
    """Print a built-in scenario as TOML, to start a file of one's own.

    \b
    Example:
      cosim scenario show paper > my.toml
    """
    from cosim.scenario import builtin_text

    click.echo(builtin_text(name), nl=False)


@scenario.command("list")
def scenario_list() -> None:
    """List the built-in scenarios."""
    from cosim.scenario import BUILTIN_SCENARIOS, load

    for name in BUILTIN_SCENARIOS:
        click.echo(f"{name}: {load(name).description}")


def main() -> None:
    cli()


if __name__ == "__main__":
    main()
