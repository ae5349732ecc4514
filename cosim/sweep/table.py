"""The output folder of a sweep: `results.csv`, one row per run, and `sweep.json`, which sweep the folder
belongs to (its scenario text, --set values and --vary keys).

A row holds the run's id, its grid point, controller, seed, status and error, then every scalar figure
of its summary (`flatten`). The table is appended and flushed as each run arrives; read back (to
resume), its cells get their types again (`parse_cell`), so that a resumed sweep returns the same rows.
"""

from __future__ import annotations

import csv
import hashlib
import json
from dataclasses import fields
from pathlib import Path
from typing import Any

from cosim.scenario import Scenario
from cosim.summary import MoveSummary, RunSummary, Timing
from cosim.sweep.errors import SweepError
from cosim.tomlio import dumps_value, loads_value

RESULTS = "results.csv"
MANIFEST = "sweep.json"
# Columns that change from one execution to the next (wall-clock measurements).
TIMING_COLUMNS = (
    "controller_time_s_median",
    "controller_time_s_p99",
    "controller_time_s_max",
    "real_time_factor",
    "wall_time_s",
)
ID_COLUMNS = ("run_id", "controller", "seed", "status", "error")
_TEXT_COLUMNS = ("run_id", "controller", "status", "error")  # never re-typed
# Fields of the summary that are columns already, or not figures of the run.
_NOT_FIGURES = {
    "scenario",
    "controller",
    "fmu",
    "status",
    "error",
    "logs",
    "deadline_misses",
}  # not of a sweep (no --realtime)


def flatten(summary: RunSummary) -> dict[str, Any]:
    """Every scalar figure of a summary by column name: nested tables joined with `_`, moves as
    move0_..., move1_..."""
    out: dict[str, Any] = {}
    for key, value in summary.to_dict().items():
        if key in _NOT_FIGURES:
            continue
        if key == "moves":
            for i, move in enumerate(value):
                out.update({f"move{i}_{k}": v for k, v in move.items()})
        elif isinstance(value, dict):
            out.update({f"{key}_{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def figure_columns(moves: int) -> list[str]:
    """The figure columns of a summary with `moves` moves, in the order of `flatten`."""
    columns = []
    for f in fields(RunSummary):
        if f.name in _NOT_FIGURES:
            continue
        if f.name == "moves":
            columns += [f"move{i}_{g.name}" for i in range(moves) for g in fields(MoveSummary)]
        elif f.name == "controller_time_s":
            columns += [f"{f.name}_{g.name}" for g in fields(Timing)]
        else:
            columns.append(f.name)
    return columns


def columns(keys: list[str], moves: int) -> list[str]:
    """The columns of a sweep over the scenario `keys` whose runs have at most `moves` moves."""
    return [*ID_COLUMNS[:1], *keys, *ID_COLUMNS[1:], *figure_columns(moves)]


class Table:
    """results.csv, one row per run, appended and flushed as each run arrives; `done` holds the rows
    by run id, those found in the file included."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = path
        self.columns = columns
        self.done: dict[str, dict[str, Any]] = _read(path, columns)
        new = not path.exists() or path.stat().st_size == 0
        self._file = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._file, columns, restval="", extrasaction="raise")
        if new:
            self._writer.writeheader()
            self._file.flush()

    def append(self, row: dict[str, Any]) -> None:
        self._writer.writerow({k: "" if v is None else v for k, v in row.items()})
        self._file.flush()
        # kept as it reads back from the file, so that a resumed sweep returns the same rows
        cells = {c: "" if row.get(c) is None else str(row[c]) for c in self.columns}
        self.done[row["run_id"]] = parse_row(cells)

    def close(self) -> None:
        self._file.close()


def _read(path: Path, columns: list[str]) -> dict[str, dict[str, Any]]:
    """The complete rows of an earlier sweep in `path`, by run id; none when there is no file."""
    done: dict[str, dict[str, Any]] = {}
    if not path.exists() or not path.stat().st_size:
        return done
    _drop_partial_line(path)
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        if next(reader, None) != columns:
            raise SweepError(f"{path} holds another sweep (its columns differ); choose another output folder")
        for values in reader:
            if len(values) == len(columns):
                row = parse_row(dict(zip(columns, values, strict=True)))
                done[row["run_id"]] = row
    return done


def _drop_partial_line(path: Path) -> None:
    """A sweep killed while writing may leave half a row: cut the file back to its last full line."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with path.open("r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def parse_row(row: dict[str, str]) -> dict[str, Any]:
    """A row as read from the file, each figure cell with its type again."""
    return {k: v if k in _TEXT_COLUMNS else parse_cell(v) for k, v in row.items()}


def parse_cell(text: str) -> Any:
    """A cell as the value it was written from: "" None, True/False, numbers, lists and tables (as
    Python writes them), else the text."""
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    if text.startswith(("[", "{")):
        try:
            return loads_value(text.replace("True", "true").replace("False", "false"))
        except ValueError:
            pass
    return text


def check_manifest(out: Path, name: str, scenario: Scenario, fixed: dict[str, Any], keys: list[str]) -> None:
    """The output folder belongs to one sweep: its base scenario (the text), its `--set` values and
    its `--vary` keys. Resuming with other ones would mix two configurations in one table; more
    seeds, controllers or values of the same keys extend it."""
    path = out / MANIFEST
    identity = {
        "scenario": name,
        "scenario_sha256": hashlib.sha256(scenario.source.encode()).hexdigest(),
        "set": {key: dumps_value(value) for key, value in sorted(fixed.items())},
        "vary": list(keys),
    }
    if path.exists():
        try:
            recorded = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise SweepError(f"{path} cannot be read ({exc}); choose another output folder") from None
        difference = _difference(recorded if isinstance(recorded, dict) else {}, identity)
        if difference:
            raise SweepError(
                f"{out} holds a sweep with {difference}; use another --out, or the same scenario, "
                f"--set values and --vary keys to resume it"
            )
        return
    path.write_text(json.dumps(identity, indent=2) + "\n", encoding="utf-8")


def _difference(recorded: dict[str, Any], identity: dict[str, Any]) -> str:
    """What differs between the sweep recorded in a folder and this one ('' when nothing does)."""
    if recorded.get("scenario_sha256") != identity["scenario_sha256"]:
        return f"another scenario ({recorded.get('scenario')!r}, a different text)"
    there, here = recorded.get("set", {}), identity["set"]  # a folder of an older version: no --set recorded
    keys = sorted(k for k in there.keys() | here.keys() if there.get(k) != here.get(k))
    if keys:
        shown = [f"{k}: {there.get(k, 'unset')} there, {here.get(k, 'unset')} here" for k in keys]
        return f"other --set values ({'; '.join(shown)})"
    vary = recorded.get("vary", identity["vary"])
    if vary != identity["vary"]:
        return f"other --vary keys ({', '.join(vary) or 'none'} there, {', '.join(identity['vary'])} here)"
    return ""
