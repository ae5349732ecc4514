"""`cosim export`: the controller of a scenario as C code and as co-simulation FMUs."""

from __future__ import annotations

import re
from pathlib import Path

import click

from cosim.cli.common import UsageFailure, load_scenario
from cosim.scenario import KINDS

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
def export(
    scenario: str, kind: str | None, sets: tuple[str, ...], out: Path | None, build_fmus: bool, fmi_version: str
) -> None:
    """Export the controller of SCENARIO (default: motor) as C99 code and as a co-simulation FMU.

    Writes OUT/c (eompc.h, eompc_config.h, eompc_data.c, eompc.c, daqp/) and, with --fmu, the
    controller FMUs OUT/<scenario>_<controller>.fmu (FMI 2.0) and ..._fmi3.fmu (FMI 3.0), which
    `cosim run SCENARIO --controller-fmu FILE` runs against the scenario's plant. Only the EOMPC
    kinds (offset-free-eompc, eompc) are exported.

    \b
    Examples:
      cosim export paper
      cosim export motor --controller eompc --out build/motor-eompc
      cosim export paper --no-fmu
      cosim run paper --controller-fmu export/paper_offset-free-eompc/paper_offset-free-eompc.fmu
    """
    from cosim.export.fmu import build_controller_fmu
    from cosim.export.generate import export_c
    from cosim.scenario import ScenarioError

    s = load_scenario(scenario, sets)
    kind = kind or s.controller.kind
    if kind not in EXPORT_KINDS:
        raise UsageFailure(f"--controller {kind}: only the EOMPC kinds are exported ({', '.join(EXPORT_KINDS)})")
    if kind in s.kind_errors:
        raise ScenarioError(s.kind_errors[kind])
    folder = out if out is not None else Path("export") / f"{s.name}_{kind}"
    exported = export_c(s, kind, folder / "c")
    click.echo(f"C sources: {exported.dir} ({', '.join(_listing(exported.dir))})")
    click.echo(f"static memory: {exported.memory_bytes} bytes (eompc_memory_bytes(), allocated once by eompc_create)")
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
    # `--ssp` (cosim.export.ssp.write_ssp: the plant and controller FMUs as one SSP system) goes here.


def _listing(folder: Path) -> list[str]:
    return [p.name + ("/" if p.is_dir() else "") for p in sorted(Path(folder).iterdir())]
