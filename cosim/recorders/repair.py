"""Logs whose writer died (SIGKILL, a crash, a power loss, a full disk) made whole again.

Such a .rrd has no RRD footer and may end in the middle of a frame; such an .mcap has no summary
section (the `mcap` package's `make_reader` cannot open it) and may end in the middle of a chunk.
`repair` keeps every complete record (an .rrd frame, an .mcap chunk with a valid CRC: every sample
that was written whole) and writes the file again with its footer or summary, through a temporary
file renamed over the original. A file that is already complete is left as it is.

    cosim repair logs/motor-offset-free-eompc-20250101-120000-000.rrd logs/...mcap
"""

from __future__ import annotations

import json
import os
import struct
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, TypeVar

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from cosim.jsonsafe import json_safe
from cosim.recorders.readers import LogReadError

# RRD: a 12-byte stream header ("RRF2", version, options), then frames of (kind: u64, length: u64,
# payload); kind 0 ends the stream (its payload the footer's manifest), after which comes a 32-byte
# trailer ending in "RRF2FOOT" and the footer version.
_RRD_MAGIC = b"RRF2"
_RRD_HEADER = 12
_FRAME = struct.Struct("<QQ")
_RRD_KINDS = (1, 2, 3)  # SetStoreInfo, ArrowMsg, BlueprintActivationCommand
_RRD_TRAILER_MAGIC = b"RRF2FOOT"
T = TypeVar("T")
_MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class Repaired:
    path: Path
    changed: bool  # False: the file was complete already
    kept_bytes: int  # of the original file: the complete records
    dropped_bytes: int  # the cut-off tail

    def describe(self) -> str:
        if not self.changed:
            return f"{self.path}: complete, left as it is"
        return f"{self.path}: repaired, kept {self.kept_bytes} bytes of complete records, dropped {self.dropped_bytes}"


def repair(path: Path, summary: dict[str, Any] | None = None, error: str | None = None) -> Repaired:
    """Repair one .rrd or .mcap log (by its suffix); LogReadError when it is neither or unreadable.
    A log without its run's summary gets one: `summary` and `error` where the caller knows them (the
    supervisor of a crashed run), else an error saying that the log was cut off."""
    path = Path(path)
    if not path.is_file():
        raise LogReadError(f"{path}: no such log file")
    if path.suffix == ".rrd":
        return repair_rrd(path, summary, error)
    if path.suffix == ".mcap":
        return repair_mcap(path, summary, error)
    raise LogReadError(f"{path}: expected a .rrd or .mcap log")


# -- RRD ---------------------------------------------------------------------------------------------


def rrd_complete_prefix(path: Path) -> tuple[int, bool]:
    """The length of the part of a .rrd made of whole frames, and whether the file is complete (ends
    with its footer)."""
    size = path.stat().st_size
    with open(path, "rb") as stream:
        header = stream.read(_RRD_HEADER)
        if len(header) < _RRD_HEADER or not header.startswith(_RRD_MAGIC):
            raise LogReadError(f"{path}: not a Rerun recording (no RRF2 header)")
        end = _RRD_HEADER
        while end + _FRAME.size <= size:
            stream.seek(end)
            kind, length = _FRAME.unpack(stream.read(_FRAME.size))
            if kind == 0:  # the end of the stream: a footer must follow
                trailer = end + _FRAME.size + length
                stream.seek(max(0, size - 12))
                complete = trailer <= size - 12 and stream.read(8) == _RRD_TRAILER_MAGIC
                return end, complete
            if kind not in _RRD_KINDS or end + _FRAME.size + length > size:
                break  # cut off, or garbage after a power loss
            end += _FRAME.size + length
    return end, False


def _copy_prefix(source: Path, length: int, dest: BinaryIO) -> None:
    with open(source, "rb") as stream:
        remaining = length
        while remaining > 0 and (block := stream.read(min(remaining, 1 << 20))):
            dest.write(block)
            remaining -= len(block)
    dest.flush()


def readable_rrd(path: Path, reader: Callable[[Path], T]) -> T:
    """`reader(path)` on the complete frames of a .rrd (a copy in TMPDIR, removed after, when the file
    ends in the middle of a frame)."""
    end, complete = rrd_complete_prefix(path)
    if complete or end == path.stat().st_size:
        return reader(path)
    with tempfile.TemporaryDirectory(prefix="cosim-read-") as folder:
        copy = Path(folder) / path.name
        with open(copy, "wb") as dest:
            _copy_prefix(path, end, dest)
        return reader(copy)


def _cut_off(t: float | None) -> str:
    when = f" after t = {t:g} s" if t is not None else ""
    return f"the log was cut off{when} (its run died; repaired by cosim repair)"


def repair_rrd(path: Path, summary: dict[str, Any] | None = None, error: str | None = None) -> Repaired:
    from rerun.chunk import RrdReader

    from cosim.recorders.readers import read_rrd, read_rrd_summary
    from cosim.recorders.rrd_rewrite import write_indexed

    size = path.stat().st_size
    end, complete = rrd_complete_prefix(path)
    if complete:
        return Repaired(path, False, size, 0)
    with tempfile.TemporaryDirectory(prefix="cosim-repair-") as folder:
        prefix = Path(folder) / path.name
        with open(prefix, "wb") as dest:
            _copy_prefix(path, end, dest)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="RRD file has no footer")
            stores = [s for s in RrdReader(prefix).recordings() if s.kind == "recording"]
        if not stores:
            raise LogReadError(f"{path}: no recording in the complete part ({end} of {size} bytes)")
        document = None
        if read_rrd_summary(prefix) is None:
            t = read_rrd(prefix)["t"]
            note = error or _cut_off(float(t[-1]) if t.size else None)
            document = json.dumps({"summary": json_safe(summary), "error": note, "samples": int(t.size)}, indent=2)
        write_indexed(prefix, stores[0].recording_id, target=path, summary=document)
    return Repaired(path, True, end, size - end)


# -- MCAP --------------------------------------------------------------------------------------------


def _mcap_has_summary(path: Path) -> bool:
    with open(path, "rb") as stream:
        try:
            return make_reader(stream).get_summary() is not None
        except (McapError, EOFError, ValueError, OSError, struct.error):
            return False


def repair_mcap(path: Path, summary: dict[str, Any] | None = None, error: str | None = None) -> Repaired:
    size = path.stat().st_size
    with open(path, "rb") as stream:
        if stream.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
            raise LogReadError(f"{path}: not an MCAP file (no MCAP magic)")
    if _mcap_has_summary(path):
        return Repaired(path, False, size, 0)
    partial = path.with_name(f".{path.name}.repairing")
    try:
        with open(path, "rb") as source, open(partial, "wb") as dest:
            kept = _copy_mcap(source, dest, path, summary, error)
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return Repaired(path, True, kept, size - kept)


def _summary_message(time_ns: int, summary: dict[str, Any] | None, error: str, samples: int) -> bytes:
    """The /summary message of `McapRecorder` (the run's summary, its error, the samples)."""
    timestamp = {"sec": time_ns // 1_000_000_000, "nsec": time_ns % 1_000_000_000}
    body = {"timestamp": timestamp, "summary": json_safe(summary), "error": error, "samples": samples}
    return json.dumps(body).encode()


class _McapCopy:
    """The records of one MCAP file written again through the `mcap` package's Writer (ids mapped)."""

    def __init__(self, dest: BinaryIO) -> None:
        self.writer = Writer(dest)
        self.writer.start(profile="", library="cosim repair (mcap-python)")
        self.schemas: dict[int, int] = {}
        self.channels: dict[int, int] = {}
        self.topics: dict[int, str] = {}  # by new channel id
        self.last_time = self.plans = 0
        self.has_summary = False

    def add(self, record: object) -> None:
        w = self.writer
        if isinstance(record, Schema):
            self.schemas[record.id] = w.register_schema(record.name, record.encoding, record.data)
        elif isinstance(record, Channel):
            schema = self.schemas.get(record.schema_id, 0)
            new = self.channels[record.id] = w.register_channel(
                record.topic, record.message_encoding, schema, record.metadata
            )
            self.topics[new] = record.topic
        elif isinstance(record, Message) and record.channel_id in self.channels:
            channel = self.channels[record.channel_id]
            w.add_message(channel, record.log_time, record.data, record.publish_time)
            self.last_time = max(self.last_time, record.log_time)
            self.plans += self.topics[channel] == "/plan"
            self.has_summary = self.has_summary or self.topics[channel] == "/summary"
        elif isinstance(record, Metadata):
            w.add_metadata(record.name, record.metadata)


def _copy_mcap(source: BinaryIO, dest: BinaryIO, path: Path, summary: dict[str, Any] | None, error: str | None) -> int:
    """Every complete record of `source` written to `dest` with a summary; the bytes of `source` kept.
    A run cut off has no /summary message: one saying so is added."""
    copy = _McapCopy(dest)
    kept = 0
    try:
        for record in StreamReader(source, validate_crcs=True, skip_magic=False).records:
            copy.add(record)
            kept = source.tell()
    except (McapError, EOFError, ValueError, OSError, struct.error):
        pass  # cut off: what was read is kept
    if not copy.channels:
        raise LogReadError(f"{path}: no complete record to keep")
    summary_channel = next((new for new, topic in copy.topics.items() if topic == "/summary"), None)
    if not copy.has_summary and summary_channel is not None:
        t = copy.last_time
        note = _summary_message(t, summary, error or _cut_off(t / 1e9 if copy.plans else None), copy.plans)
        copy.writer.add_message(summary_channel, t, note, t)
    copy.writer.finish()  # type: ignore[no-untyped-call]  # the mcap package leaves it untyped
    return kept
