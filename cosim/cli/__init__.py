"""The `cosim` command line: a thin layer that parses, calls one library function, and reports.

Errors are one line `Error: ...` on stderr with the exit code of `cosim.errors` (CosimError.exit_code:
2 for bad input such as usage, a scenario or an FMU file, 1 for a run that fails); `--debug` shows the
traceback instead. The commands are in `simulate` (run, compare, sweep), `plant` (build, inspect,
identify) and `files` (view, scenario).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
from typing import Any, NoReturn

import click

from cosim.cli import files, plant, simulate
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
        except click.Abort:
            click.echo("Error: interrupted", err=True)
            sys.exit(1)
        except click.ClickException as exc:
            click.echo(f"Error: {exc.format_message()}", err=True)
            sys.exit(2 if isinstance(exc, click.UsageError) else exc.exit_code)
        except Exception as exc:
            error_code = _classify(exc)
            if error_code is None or debug:
                raise
            _fail(exc, error_code)
        # not standalone, click returns the code of an Exit (0 after --help) instead of exiting
        sys.exit(code if isinstance(code, int) else 0)


def _fail(exc: Exception, code: int) -> NoReturn:
    """One line for the error, one for the logs a failed run kept; then exit with `code`."""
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


for _command in (
    simulate.run,
    simulate.compare,
    simulate.sweep,
    plant.build,
    plant.identify,
    plant.inspect,
    files.view,
    files.scenario,
):
    cli.add_command(_command)


def main() -> None:
    cli()
