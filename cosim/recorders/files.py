"""Open the recorders of one run by kind."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from cosim.recorders.base import Recorder, RecorderError
from cosim.recorders.live import LiveRecorder
from cosim.recorders.mcapfile import McapRecorder
from cosim.recorders.rrd import RerunRecorder
from cosim.signals import RunInfo

RECORDER_KINDS: dict[str, type] = {"rrd": RerunRecorder, "mcap": McapRecorder}
STREAM_KINDS: dict[str, type] = {"live": LiveRecorder}  # no file: to the viewer of cosim.recorders.live


def open_recorders(kinds: Iterable[str], stem: Path, info: RunInfo) -> list[Recorder]:
    """One recorder per kind ("rrd", "mcap"), writing `stem.rrd` and `stem.mcap`.

    Creates the folder of `stem`. No kinds give no recorders, which is a valid run.
    Example: `open_recorders(["rrd", "mcap"], Path("logs/motor-eompc-20250101T120000"), info)`.
    """
    kinds = list(dict.fromkeys(kinds))
    unknown = [kind for kind in kinds if kind not in RECORDER_KINDS and kind not in STREAM_KINDS]
    if unknown:
        raise RecorderError(f"log kind: expected one of {sorted(RECORDER_KINDS)} but found {unknown[0]!r}")
    stem = Path(stem)
    if kinds:
        stem.parent.mkdir(parents=True, exist_ok=True)
    recorders: list[Recorder] = []
    try:
        for kind in kinds:
            factory = RECORDER_KINDS.get(kind) or STREAM_KINDS[kind]
            recorders.append(factory(stem.with_name(f"{stem.name}.{kind}"), info))
    except BaseException as exc:
        for recorder in recorders:
            recorder.close(error=f"opening the other recorders failed: {exc}")
        raise
    return recorders
