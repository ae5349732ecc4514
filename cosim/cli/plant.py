"""The commands on plant FMUs: `cosim build`, `cosim inspect`, `cosim identify`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from cosim import interrupts
from cosim.cli.common import UsageFailure, assignments, progress_bar, progress_enabled
from cosim.outputs import writable_file, writable_folder


@click.command()
@click.option("--out", type=click.Path(path_type=Path), help="Folder for the .fmu files (default: the user cache).")
def build(out: Path | None) -> None:
    """Build the plant FMUs (FMI 2.0 and 3.0) from their C sources, into the user cache
    ($COSIM_FMU_DIR, else $XDG_CACHE_HOME/offset-free-eompc/fmus, else ~/.cache/...) or --out.

    \b
    Examples:
      cosim build
      cosim build --out build/fmus
    """
    import models

    if out is not None:
        writable_folder(out, "--out")
    for path in models.build_all(out):
        click.echo(str(path))


@click.command()
@click.argument("fmu")
@click.option(
    "--fmi-version",
    type=click.Choice(["2", "3"]),
    default="2",
    show_default=True,
    help="Of a built-in plant (builtin:NAME): FMI 2.0 or 3.0.",
)
def inspect(fmu: str, fmi_version: str) -> None:
    """Show an FMU's FMI version, kinds and variables. FMU is a file, or builtin:NAME for a plant
    of models/ (built into the cache first when needed).

    \b
    Examples:
      cosim inspect builtin:linear_motor
      cosim inspect builtin:flexible_axis --fmi-version 3
      cosim inspect my_axis.fmu
    """
    from cosim.report import print_fmu

    print_fmu(fmu_file(fmu, int(fmi_version)))


def fmu_file(name: str, fmi_version: int = 2) -> Path:
    """The file of `name`: a path, or builtin:NAME built (when needed) with a word on stderr."""
    import models
    from cosim.scenario import BUILTIN_FMU_PREFIX

    choices = ", ".join(f"{BUILTIN_FMU_PREFIX}{plant}" for plant in models.PLANTS)
    if name.startswith(BUILTIN_FMU_PREFIX):
        plant = name[len(BUILTIN_FMU_PREFIX) :]
        if plant not in models.PLANTS:
            raise UsageFailure(f"unknown built-in plant {name!r}: expected one of {choices}")
        return models.ensure_fmu(plant, fmi_version, announce=lambda line: click.echo(line, err=True))
    builtin = {models.fmu_path(p, v).name: f"{BUILTIN_FMU_PREFIX}{p}" for p in models.PLANTS for v in (2, 3)}
    if not Path(name).exists() and Path(name).name in builtin:  # the file name of a built-in plant's FMU
        version = " --fmi-version 3" if "_fmi3" in name else ""
        raise UsageFailure(
            f"FMU {name!r} does not exist; the built-in plant is `cosim inspect {builtin[Path(name).name]}{version}`"
        )
    return Path(name)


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
    with interrupts.after_imports():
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
