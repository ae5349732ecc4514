"""The `cosim` command line: a thin layer that parses, calls one library function, and reports.

Errors are one line `Error: ...` on stderr with the exit code of `cosim.errors` (CosimError.exit_code:
2 for bad input such as usage, a scenario or an FMU file, 1 for a run that fails, 128 + the signal for
work stopped by SIGINT, SIGTERM or SIGHUP: 130, 143, 129); `--debug` also shows the traceback.
The commands are in `simulate` (run, compare, sweep), `plant` (build, inspect, identify),
`files` (view, scenario) and `repair`.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, NoReturn

import click

from cosim import interrupts
from cosim.cli import export, files, plant, repair, simulate
from cosim.cli.common import UsageFailure
from cosim.errors import EXIT_BAD_INPUT, EXIT_FAILED, CosimError

__all__ = ["cli", "main", "UsageFailure"]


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

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> NoReturn:
        """Always standalone: exits with the command's code, or an error's (see `_classify`)."""
        debug = "--debug" in (sys.argv[1:] if args is None else args)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.NoArgsIsHelpError as exc:  # bare `cosim`, `cosim scenario`: help, as git does
            click.echo(exc.ctx.get_help())
            sys.exit(0)
        except click.Abort as exc:  # click's form of a KeyboardInterrupt (a stop signal, cosim.interrupts)
            _interrupted(exc)
        except click.ClickException as exc:
            click.echo(f"Error: {exc.format_message()}", err=True)
            sys.exit(2 if isinstance(exc, click.UsageError) else exc.exit_code)
        except Exception as exc:
            error_code = _classify(exc)
            if error_code is None:
                raise
            if debug:  # the traceback, but the exit code of the error (2 stays 2)
                traceback.print_exc()
            _fail(exc, error_code)
        # not standalone, click returns the code of an Exit (0 after --help) instead of exiting
        sys.exit(code if isinstance(code, int) else 0)


def _interrupted(exc: BaseException) -> NoReturn:
    signum = interrupts.signum_of(exc)
    click.echo(f"Error: interrupted by {interrupts.signal_name(signum)}", err=True)
    sys.exit(interrupts.exit_code(signum))


def _fail(exc: Exception, code: int) -> NoReturn:
    """One line for the error, one for the logs a failed run kept; then exit with `code`."""
    message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    click.echo(f"Error: {message}", err=True)
    logs = getattr(getattr(exc, "summary", None), "logs", None)
    kept = [p for p in (logs or {}).values() if p and Path(p).is_file()]
    if kept:
        click.echo(f"Logs up to the failure: {', '.join(kept)}", err=True)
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
      cosim repair logs/RUN.rrd logs/RUN.mcap   # logs of a run killed by SIGKILL or a power loss

    \b
    Exit codes:
      0  done
      1  a run, an experiment or the viewer failed (logs kept up to the failure); a sweep
         with failed runs (each row says why; all others were done)
      2  bad input, before any work: usage, a scenario value out of range, an FMU or model
         file, a sweep grid too large, an output that cannot be written, a port in use
      128+N  stopped by signal N between samples, logs finalised: 130 SIGINT (Ctrl-C),
         143 SIGTERM, 129 SIGHUP
    """


for _command in (
    simulate.run,
    simulate.compare,
    simulate.sweep,
    plant.build,
    plant.identify,
    plant.inspect,
    files.view,
    files.scenario,
    repair.repair,
    export.export,
):
    cli.add_command(_command)


def main() -> None:
    try:
        cli()
    except KeyboardInterrupt as exc:  # outside the command (while reporting an error, say)
        _interrupted(exc)
