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
@click.option(
    "--integrator/--no-integrator",
    default=None,
    help="Force a pole at z = 1, or none (default: decided from the data, the evidence reported).",
)
@click.option(
    "--amplitude", type=click.FloatRange(min=0, min_open=True), help="PRBS excitation amplitude [A] (default 1.5)."
)
@click.option(
    "--clock",
    type=click.FloatRange(min=0, min_open=True),
    help="Shortest hold of the PRBS excitation [s] (default 0.1; shorter to excite a resonance).",
)
@click.option("--kp", type=float, help="Gain of the position feedback that follows the reference [A/m] (default 30).")
@click.option(
    "--travel",
    type=click.FloatRange(min=0),
    help="The triangular position reference goes to start +- travel [m] (default 0.05; 0: none).",
)
@click.option(
    "--speed",
    type=click.FloatRange(min=0, min_open=True),
    help="Speed of the triangular reference [m/s] (default 0.4).",
)
@click.option(
    "--band",
    type=click.FloatRange(min=0, min_open=True),
    help="The axis must stay within start +- band [m] (default 0.1).",
)
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), help="Experiment length [s] (default 20).")
@click.option(
    "-o", "--out", type=click.Path(path_type=Path), help="Model file to write (default: <FMU name>.model.toml)."
)
@click.option("--json", "json_out", is_flag=True, help="Print poles, DC gain, friction, integrator and fit as JSON.")
def identify(
    fmu: Path,
    input_name: str,
    output_name: str,
    order: int,
    sample_time: float,
    sets: tuple[str, ...],
    integrator: bool | None,
    amplitude: float | None,
    clock: float | None,
    kp: float | None,
    travel: float | None,
    speed: float | None,
    band: float | None,
    duration: float | None,
    out: Path | None,
    json_out: bool,
) -> None:
    """Identify a discrete model and the friction of FMU from an experiment on the FMU itself.

    A position feedback makes the axis follow a slow triangle (start +- travel, at speed) inside
    its band while a PRBS is added to the current, so that it keeps moving one way along each ramp
    and its friction keeps a known sign. The model (current to position) and the Coulomb friction
    are fitted together on part of the data (one-direction motion only) and checked on the rest;
    integrator or not is decided from the data.

    \b
    Examples:
      cosim identify axis.fmu --input i_q --output x_load --order 4 -o axis.toml
      cosim identify flexible_axis.fmu --input motor_current --output load_position \\
          --order 4 --clock 0.02 --amplitude 0.75
    """
    from cosim import identify as idm
    from cosim.fmu import Mapping

    target = writable_file(out or Path(f"{Path(fmu).stem}.model.toml"), "-o")
    parameters = assignments(sets)
    options: dict[str, Any] = {"amplitude": amplitude, "clock": clock, "kp": kp, "duration": duration}
    options |= {"travel": travel, "speed": speed, "band": band}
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
