"""The commands on plant FMUs: `cosim build`, `cosim inspect`, `cosim identify`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from cosim.cli.common import assignments, progress_bar, progress_enabled
from cosim.outputs import writable_file, writable_folder


@click.command()
@click.option("--out", type=click.Path(path_type=Path), help="Folder for the .fmu files (default: the user cache).")
def build(out: Path | None) -> None:
    """Build the plant FMUs (FMI 2.0 and 3.0) from their C sources.

    \b
    Example:
      cosim build --out build/fmus
    """
    import models

    if out is not None:
        writable_folder(out, "--out")
    for path in models.build_all(out):
        click.echo(str(path))


@click.command()
@click.argument("fmu", type=click.Path(path_type=Path))
def inspect(fmu: Path) -> None:
    """Show an FMU's FMI version, kinds and variables.

    \b
    Example:
      cosim inspect linear_motor.fmu
    """
    from cosim.report import print_fmu

    print_fmu(fmu)


@click.command()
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

    target = writable_file(out or Path(f"{Path(fmu).stem}.model.toml"), "-o")
    parameters = assignments(sets)
    options: dict[str, Any] = {"amplitude": amplitude, "clock": clock, "kp": kp, "duration": duration}
    settings = idm.IdentifySettings(integrator=integrator, **{k: v for k, v in options.items() if v is not None})
    with progress_bar("identifying", progress_enabled(json_out)):
        result = idm.identify(
            fmu,
            Mapping(input_name, output_name, None, None),
            order=order,
            dt=sample_time,
            parameters=parameters,
            settings=settings,
        )
    path = idm.write_model(target, result)
    if json_out:
        click.echo(json.dumps({"model": str(path), **result.to_dict()}))
    else:
        from cosim.report import print_identification

        print_identification(result, path)
    warning = idm.poor_fit_warning(result)
    if warning is not None:
        click.echo(f"Warning: {warning}", err=True)
