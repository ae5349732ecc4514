"""What the commands share: the input error, the one progress bar, loading a scenario, `NAME=VALUE`
items."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from cosim.errors import InputError
from cosim.tomlio import parse_value

if TYPE_CHECKING:
    from cosim.scenario import Scenario


class UsageFailure(InputError):
    """Bad input from the user: exit code 2."""


class Update(Protocol):
    def __call__(self, done: int, total: int, failed: int = 0) -> None: ...


def progress_enabled(json_out: bool) -> bool:
    """A bar on a terminal unless the output is JSON; COSIM_PROGRESS=1 forces it."""
    return not json_out and sys.stderr.isatty() or os.environ.get("COSIM_PROGRESS") == "1"


@contextmanager
def progress_bar(label: str, enabled: bool, *, failures: bool = False) -> Iterator[Update | None]:
    """A rich progress bar on stderr, gone when done; yields `update(done, total, failed=0)`, or None
    when disabled. `failures` adds a count of the failed items."""
    if not enabled:
        yield None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeRemainingColumn,
    )

    failed_column = [TextColumn("{task.fields[failed]} failed")] if failures else []
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TaskProgressColumn(),
        MofNCompleteColumn(),
        *failed_column,
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as bar:
        task = bar.add_task(label, total=None, failed=0)

        def update(done: int, total: int, failed: int = 0) -> None:
            bar.update(task, completed=done, total=total, failed=failed)

        yield update


def load_scenario(
    scenario: str, sets: tuple[str, ...], model_file: Path | None = None, fmu: Path | None = None
) -> Scenario:
    """The scenario (a built-in name or a file) with the `--set` items, model file and FMU applied."""
    from cosim.scenario import load

    if model_file is not None and not Path(model_file).is_file():
        raise UsageFailure(f"model file {str(model_file)!r} does not exist")
    return load(scenario, list(sets), model_file=model_file, plant_fmu=fmu)


def assignments(sets: tuple[str, ...]) -> dict[str, Any]:
    """`NAME=VALUE` items by name (values read by `cosim.tomlio.parse_value`: TOML, else a bare word)."""
    values = {}
    for item in sets:
        name, sep, raw = item.partition("=")
        if not sep or not name.strip():
            raise UsageFailure(f"bad --set {item!r}: expected NAME=VALUE, for example friction_model=off")
        values[name.strip()] = parse_value(raw)
    return values
