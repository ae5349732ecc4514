"""The `cosim` console script (and `python -m cosim`): stop signals are handled before the CLI is
imported, so that Ctrl-C, SIGTERM or SIGHUP at any moment give one line and exit 128 + the signal."""

from __future__ import annotations

import sys


def main() -> None:
    try:
        from cosim import interrupts

        interrupts.install()
        from cosim.cli import main as cli_main
    except KeyboardInterrupt as exc:  # while Python imports the command line
        from cosim import interrupts

        signum = interrupts.signum_of(exc)
        sys.stderr.write(f"Error: interrupted by {interrupts.signal_name(signum)} while starting\n")
        sys.exit(interrupts.exit_code(signum))
    cli_main()
