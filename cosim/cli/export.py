"""`cosim export`: the controller of a scenario as C code and as co-simulation FMUs."""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import click

from cosim import interrupts
from cosim.cli.common import UsageFailure, load_scenario
from cosim.scenario import KINDS, Scenario

EXPORT_KINDS = ("offset-free-eompc", "eompc")
_VERSIONS = {"2": (2,), "3": (3,), "both": (2, 3)}


def fmu_name(scenario: str, kind: str, fmi_version: int) -> str:
    """``<scenario>_<kind>.fmu`` (FMI 2.0) or ``<scenario>_<kind>_fmi3.fmu`` (FMI 3.0)."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{scenario}_{kind}")
    return f"{stem}.fmu" if fmi_version == 2 else f"{stem}_fmi{fmi_version}.fmu"


@click.command()
@click.argument("scenario", default="motor", metavar="[SCENARIO]")
@click.option("--controller", "kind", type=click.Choice(KINDS), help="Controller (default: the scenario's).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a scenario key (repeatable).")
@click.option(
    "--model",
    "model_file",
    type=click.Path(path_type=Path),
    help="Controller model file ([model] dt, A, B, C; [friction]), e.g. from `cosim identify`.",
)
@click.option(
    "--plant-fmu",
    "fmu",
    type=click.Path(path_type=Path),
    help="With --ssp: the plant FMU of the system (FMI 2.0; default: the scenario's).",
)
@click.option("--input", "input_name", metavar="NAME", help="With --plant-fmu: its variable of the motor current [A].")
@click.option("--output", "output_name", metavar="NAME", help="With --plant-fmu: its measured position [m].")
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    help="Folder to write into (default: export/<scenario>_<controller>); the C sources go to OUT/c.",
)
@click.option("--fmu/--no-fmu", "build_fmus", default=True, show_default=True, help="Build the controller FMU(s).")
@click.option(
    "--fmi-version",
    type=click.Choice(list(_VERSIONS)),
    default="both",
    show_default=True,
    help="FMI version(s) of the controller FMU.",
)
@click.option(
    "--ssp",
    "write_system",
    is_flag=True,
    help="Also write OUT/<scenario>_<controller>.ssp: the plant and the controller FMU as one SSP system (libcosim).",
)
def export(
    scenario: str,
    kind: str | None,
    sets: tuple[str, ...],
    model_file: Path | None,
    fmu: Path | None,
    input_name: str | None,
    output_name: str | None,
    out: Path | None,
    build_fmus: bool,
    fmi_version: str,
    write_system: bool,
) -> None:
    """Export the controller of SCENARIO (default: motor) as C99 code and as a co-simulation FMU.

    Writes OUT/c (eompc.h, eompc_config.h, eompc_data.c, eompc.c, daqp/) and, with --fmu, the
    controller FMUs OUT/<scenario>_<controller>.fmu (FMI 2.0) and ..._fmi3.fmu (FMI 3.0), which
    `cosim run SCENARIO --controller-fmu FILE` runs against the scenario's plant. Only the EOMPC
    kinds (offset-free-eompc, eompc) are exported.

    With --ssp it also writes OUT/<scenario>_<controller>.ssp, the plant FMU (FMI 2.0) and a controller
    FMU connected, for libcosim or another SSP master. Such a master steps both FMUs in parallel, so the
    current reaches the plant a sample late: that system's controller is exported with
    controller.input_delay = 1 (unless --set gives another), and `cosim run SCENARIO --set
    controller.input_delay=1 --actuation-delay 1` is the same loop here.

    \b
    Examples:
      cosim export paper
      cosim export motor --controller eompc --out build/motor-eompc
      cosim export paper --no-fmu
      cosim export paper --ssp
      cosim export --model my_axis.toml --ssp --plant-fmu my_axis.fmu --input i_q --output x_load
    """
    with interrupts.after_imports():
        from cosim.export.fmu import build_controller_fmu
        from cosim.export.generate import export_c
    from cosim.scenario import ScenarioError

    plant = PlantChoice(fmu, input_name, output_name)
    if fmu is None and (input_name or output_name):
        raise UsageFailure("--input/--output: expected --plant-fmu with them (they name its variables)")
    s = plant.mapped(load_scenario(scenario, sets, model_file, fmu))
    kind = kind or s.controller.kind
    if kind not in EXPORT_KINDS:
        raise UsageFailure(f"--controller {kind}: only the EOMPC kinds are exported ({', '.join(EXPORT_KINDS)})")
    if kind in s.kind_errors:
        raise ScenarioError(s.kind_errors[kind])
    folder = out if out is not None else Path("export") / f"{s.name}_{kind}"
    exported = export_c(s, kind, folder / "c")
    click.echo(f"C sources: {exported.dir} ({', '.join(_listing(exported.dir))})")
    click.echo(
        f"memory: {exported.memory_bytes} bytes allocated once by eompc_create (eompc_memory_bytes()), then nothing"
    )
    click.echo(
        f"tables: n = {exported.n}, nd = {exported.nd}, m = {exported.m}, p = {exported.p}, "
        f"N_min = {exported.n_min}, N_max = {exported.n_max}, dt = {exported.dt:g} s; "
        f"constant tables {exported.table_bytes} bytes (eompc_data.c)"
    )
    if build_fmus:
        for version in _VERSIONS[fmi_version]:
            target = folder / fmu_name(s.name, kind, version)
            build_controller_fmu(exported, version, target)
            click.echo(f"FMU (FMI {version}.0): {target}")
    if write_system:
        _write_system(scenario, kind, sets, model_file, plant, folder)
    elif fmu is not None:
        raise UsageFailure("--plant-fmu: expected --ssp with it (the plant is only part of the SSP system)")


@dataclass(frozen=True)
class PlantChoice:
    """The plant FMU of `--plant-fmu` and the names of its variables (None: the scenario's)."""

    fmu: Path | None
    input: str | None
    output: str | None

    def mapped(self, s: Scenario) -> Scenario:
        from cosim.fmu import map_variables

        return map_variables(s, input=self.input, position=self.output, velocity=None, disturbance=None)


def _write_system(
    scenario: str, kind: str, sets: tuple[str, ...], model_file: Path | None, plant_choice: PlantChoice, folder: Path
) -> None:
    """The SSP system of the scenario: its plant (FMI 2.0) and a controller FMU for a parallel master."""
    with interrupts.after_imports():
        from cosim.export.fmu import build_controller_fmu
        from cosim.export.generate import export_c
        from cosim.export.ssp import write_ssp
        from cosim.master import plant_path

    fmu = plant_choice.fmu
    if any(item.split("=", 1)[0].endswith("input_delay") for item in sets):
        s = plant_choice.mapped(load_scenario(scenario, sets, model_file, fmu))
    else:
        delayed = (*sets, "controller.input_delay=1", "controller.adaptation=false")
        s = plant_choice.mapped(load_scenario(scenario, delayed, model_file, fmu))
        click.echo(
            "SSP system: its controller is exported with controller.input_delay = 1 (a parallel master) "
            "and controller.adaptation = false (not modelled with a delay)"
        )
    if s.settle_before and not any(item.split("=", 1)[0] == "settle_before" for item in sets):
        s = replace(s, settle_before=0.0)  # write_ssp refuses a hold that --set asks for
        click.echo("SSP system: without the servo hold before t = 0 (settle_before = 0: both FMUs start at t = 0)")
    plant = plant_path(replace(s, plant=replace(s.plant, fmi_version=2)), fmu)
    with tempfile.TemporaryDirectory(prefix="cosim-ssp-") as work:  # the FMU goes into the .ssp
        system_c = export_c(s, kind, Path(work) / "c")
        controller = build_controller_fmu(system_c, 2, Path(work) / fmu_name(s.name, kind, 2))
        target = write_ssp(plant, controller, s, folder / f"{s.name}_{kind}.ssp", kind=kind)
    click.echo(f"SSP system: {target} (run it with cosim.export.libcosim_run.run_ssp, or any SSP master)")


def _listing(folder: Path) -> list[str]:
    return [p.name + ("/" if p.is_dir() else "") for p in sorted(Path(folder).iterdir())]
