"""The commands that show files: `cosim view` (a recording) and `cosim scenario` (the built-in scenarios)."""

from __future__ import annotations

from pathlib import Path

import click

from cosim import interrupts
from cosim.cli.common import UsageFailure


@click.command()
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
    with interrupts.after_imports():
        from cosim import viewer

    if not log.exists():
        raise UsageFailure(f"recording {str(log)!r} does not exist")
    if log.suffix != ".rrd":
        raise UsageFailure(f"{str(log)!r} is not a Rerun recording: expected a .rrd file")
    if web:
        viewer.serve_forever(log, port=port, echo=lambda line: click.echo(line, err=True))
    else:
        viewer.open_viewer(log)


@click.group()
def scenario() -> None:
    """Built-in scenarios: list them, print one as TOML to start a file of one's own.

    \b
    Examples:
      cosim scenario list
      cosim scenario show motor > my.toml
    """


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
    """List the built-in scenarios, each with its description.

    \b
    Example:
      cosim scenario list
    """
    from cosim.scenario import BUILTIN_SCENARIOS, load

    for name in BUILTIN_SCENARIOS:
        click.echo(f"{name}: {load(name).description}")
