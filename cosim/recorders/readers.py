"""Read the recorded logs back: every scalar signal by its `SCALAR_FIELDS` name.

Both readers return `t` in ascending order, rounded to the nanosecond as both logs store it, and
the other fields as float64 (NaN where a signal was absent). Both also read files whose writer died
mid-run (no footer, perhaps cut in the middle of a record): the .rrd is streamed chunk by chunk up to
its last complete frame, the .mcap record by record up to the last complete chunk.
"""

from __future__ import annotations

import json
import struct
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader
from rerun.chunk import Chunk, RrdReader

from cosim.errors import FailureError
from cosim.recorders.mcapfile import FIELD_OF_KEY
from cosim.recorders.rrd_layout import FIELDS_OF_ENTITY, TIMELINE
from cosim.signals import SCALAR_FIELDS


class LogReadError(FailureError, ValueError):
    """A log file cannot be read, or holds inconsistent data."""


def _assemble(
    times: dict[str, list[np.ndarray]], values: dict[str, list[np.ndarray]], path: Path
) -> dict[str, np.ndarray]:
    """One array per field on common, ascending times.

    A file whose writer died mid-batch may hold a few more samples of some signals than of others:
    the result stops at the last sample that all signals have.
    """
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for field in SCALAR_FIELDS[1:]:
        if field not in times:
            continue
        t = np.concatenate(times[field])
        v = np.concatenate(values[field]).astype(np.float64)
        order = np.argsort(t, kind="stable")
        series[field] = (t[order], v[order])
    n = min((t.size for t, _ in series.values()), default=0)
    t_ref = next(iter(series.values()))[0][:n] if series else np.empty(0, dtype=np.int64)
    for field, (t, _) in series.items():
        if not np.array_equal(t[:n], t_ref):
            raise LogReadError(f"{path}: {field} is sampled at other times than {next(iter(series))}")
    result = {"t": t_ref / 1e9}
    for field in SCALAR_FIELDS[1:]:
        result[field] = series[field][1][:n] if field in series else np.full(n, np.nan)
    return result


def _rrd_chunks(path: Path) -> list[Chunk]:
    """All chunks of a .rrd file, streamed: also a file without footer (its writer died), or cut off
    in the middle of a frame (its complete frames)."""
    from cosim.recorders.repair import readable_rrd

    def chunks(complete: Path) -> list[Chunk]:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="RRD file has no footer")  # streaming handles it
            return RrdReader(complete).stream().to_chunks()

    return readable_rrd(path, chunks)


def read_rrd(path: Path) -> dict[str, np.ndarray]:
    """The scalar signals of a .rrd file written by `RerunRecorder`, keyed by `SCALAR_FIELDS`.

    Each plotted entity holds several series: every row has one value per series, in the order of
    `FIELDS_OF_ENTITY` (the entity's `SeriesLines` names them in the same order).
    """
    path = Path(path)
    fields_of = {"/" + entity: fields for entity, fields in FIELDS_OF_ENTITY.items()}
    times: dict[str, list[np.ndarray]] = {}
    values: dict[str, list[np.ndarray]] = {}
    try:
        chunks = _rrd_chunks(path)
    except (OSError, ValueError) as exc:
        raise LogReadError(f"{path}: cannot read the recording: {exc}") from exc
    for chunk in chunks:
        fields = fields_of.get(chunk.entity_path)
        if fields is None or chunk.is_static or TIMELINE not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "Scalars:scalars" not in names:
            continue
        scalars = batch.column(names.index("Scalars:scalars"))
        k = len(fields)
        if scalars.null_count or np.any(scalars.value_lengths().to_numpy(zero_copy_only=False) != k):
            raise LogReadError(
                f"{path}: {chunk.entity_path} has rows without exactly {k} scalars ({', '.join(fields)})"
            )
        t = batch.column(names.index(TIMELINE)).cast("int64").to_numpy()
        rows = scalars.flatten().to_numpy(zero_copy_only=False).reshape(-1, k)
        for j, field in enumerate(fields):
            times.setdefault(field, []).append(t)
            values.setdefault(field, []).append(rows[:, j])
    return _assemble(times, values, path)


def read_rrd_summary(path: Path) -> dict[str, Any] | None:
    """The `run/summary` document of a .rrd file ({"summary", "error", "samples"}), None if absent."""
    for chunk in _rrd_chunks(Path(path)):
        if chunk.entity_path != "/run/summary":
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "TextDocument:text" in names:
            texts = batch.column(names.index("TextDocument:text")).flatten().to_pylist()
            if texts:
                document: dict[str, Any] = json.loads(texts[-1])
                return document
    return None


def _mcap_messages(path: Path) -> tuple[dict[int, Channel], list[Message], list[Metadata]]:
    """All channels, messages and metadata of an .mcap file, up to the last complete record.

    Streams the file rather than using its summary, so it reads files without a footer too.
    """
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: list[Metadata] = []
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    metadata.append(record)
        except (McapError, EOFError, ValueError, OSError, struct.error) as exc:  # a file cut off mid-record
            if not messages and not channels:
                raise LogReadError(f"{path}: not a readable MCAP file: {exc}") from exc
    return channels, messages, metadata


def read_mcap(path: Path) -> dict[str, np.ndarray]:
    """The scalar signals of an .mcap file written by `McapRecorder`, keyed by `SCALAR_FIELDS`."""
    path = Path(path)
    channels, messages, _ = _mcap_messages(path)
    topic_of = {cid: channel.topic for cid, channel in channels.items()}
    times: dict[str, list[np.ndarray]] = {}
    values: dict[str, list[np.ndarray]] = {}
    by_topic: dict[str, list[Message]] = {}
    for message in messages:
        by_topic.setdefault(topic_of.get(message.channel_id, ""), []).append(message)
    decoded_of: dict[str, list[dict[str, Any]]] = {}
    for (topic, key), field in FIELD_OF_KEY.items():
        if field not in SCALAR_FIELDS or topic not in by_topic:
            continue
        if topic not in decoded_of:
            decoded_of[topic] = [json.loads(m.data) for m in by_topic[topic]]
        decoded = decoded_of[topic]
        t = np.array([d["timestamp"]["sec"] * 1_000_000_000 + d["timestamp"]["nsec"] for d in decoded], dtype=np.int64)
        v = np.array([np.nan if d.get(key) is None else d[key] for d in decoded], dtype=np.float64)
        times[field] = [t]
        values[field] = [v]
    return _assemble(times, values, path)


def read_mcap_summary(path: Path) -> dict[str, Any] | None:
    """The last `/summary` message of an .mcap file ({"summary", "error", "samples"}), None if absent."""
    channels, messages, _ = _mcap_messages(Path(path))
    summary_ids = {cid for cid, channel in channels.items() if channel.topic == "/summary"}
    found = [m for m in messages if m.channel_id in summary_ids]
    if not found:
        return None
    body: dict[str, Any] = json.loads(found[-1].data)
    body.pop("timestamp", None)
    return body


def read_mcap_run_info(path: Path) -> dict[str, str] | None:
    """The `run_info` metadata record of an .mcap file, None if absent."""
    _, _, metadata = _mcap_messages(Path(path))
    for record in metadata:
        if record.name == "run_info":
            return dict(record.metadata)
    return None
