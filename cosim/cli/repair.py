"""`cosim repair`: logs whose run was killed, crashed or ran out of disk made whole again."""

from __future__ import annotations

from pathlib import Path

import click

from cosim import interrupts


@click.command()
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path), metavar="LOG...")
def repair(logs: tuple[Path, ...]) -> None:
    """Restore .rrd and .mcap logs cut off by SIGKILL, a crash, a power loss or a full disk.

    Every complete record is kept (every sample written whole); the .rrd gets its RRD footer back
    (`rerun rrd verify` passes), the .mcap its summary (`mcap`'s make_reader opens it, `rerun mcap
    check` passes). Complete files are left as they are. Exit code 1 when a file cannot be repaired.

    \b
    Examples:
      cosim repair logs/motor-offset-free-eompc-20250101-120000-000.rrd
      cosim repair logs/*.rrd logs/*.mcap
    """
    with interrupts.after_imports():
        from cosim.recorders.repair import repair as repair_log

    for path in logs:
        click.echo(repair_log(path).describe())
