"""The MCAP recorder: JSON messages with JSON-schema channels that Foxglove plots as they are.

Topics (one message per control sample on each, `timestamp` = simulated time as {sec, nsec},
log_time = publish_time = simulated time in ns):
- `/position`: reference, measured, true, velocity, error (= reference - true), error_measured (m, m/s)
- `/current`: applied, min, max, target (u_ref) (A)
- `/disturbance`: acting, estimate (A)
- `/horizon`: N, K_star, motion_time_remaining (s)
- `/solver`: solve_time_s, qps, iterations, status
- `/plan`: dt, position (N_max + 1 values, m), current (N_max values, A); value k is at t + k * dt
- `/run_info` (first message) and `/summary` (last message: summary, error, samples); the run info
  is also the file's `run_info` metadata record.

Scalars are written with 17 significant digits, which read back as the same float64; NaN (a signal
that is absent) is written as null. Plans are written with 9 decimals (nm, nA).

The file is written by a small chunk writer (records of the `mcap` package, messages packed per
batch): the `mcap` Writer costs about 3 us per message, and six messages per sample are too many for
a loop that must run 100 times faster than real time. One zstd chunk per `FLUSH_PERIOD_S` (0.5 s
simulated), flushed to the file, so a process that dies loses at most that much; the summary
section and footer are written on close. The chunk index of the summary (one record per chunk, 7200
an hour) is spooled to an unnamed temporary file in the log's folder as it is written, and copied
into the summary on close, so that memory stays flat however long the run.
"""

from __future__ import annotations

import contextlib
import json
import struct
import tempfile
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import BinaryIO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    Schema,
    Statistics,
    SummaryOffset,
)

from cosim.jsonsafe import json_safe
from cosim.recorders.base import FLUSH_PERIOD_S, Batch, RecorderError, SampleBuffer, time_to_ns
from cosim.signals import RunInfo, Signals

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "cosim recorders (mcap records)"

# topic -> ((JSON key, field of Signals or derived, unit), ...)
TOPICS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "/position": (
        ("reference", "position_ref", "m"),
        ("measured", "position_measured", "m"),
        ("true", "position_true", "m"),
        ("velocity", "velocity", "m/s"),
        ("error", "error", "m, reference - true position"),
        ("error_measured", "error_measured", "m, reference - measured position"),
    ),
    "/current": (
        ("applied", "current", "A"),
        ("min", "current_min", "A"),
        ("max", "current_max", "A"),
        ("target", "current_target", "A, steady-state current u_ref"),
    ),
    "/disturbance": (
        ("acting", "disturbance_acting", "A"),
        ("estimate", "disturbance_estimate", "A"),
    ),
    "/horizon": (
        ("N", "horizon", "samples"),
        ("K_star", "k_star", "samples to the requested arrival"),
        ("motion_time_remaining", "motion_time_remaining", "s"),
    ),
    "/solver": (
        ("solve_time_s", "solve_time_s", "s, controller wall time"),
        ("qps", "qps", "QPs solved this step"),
        ("iterations", "iterations", "solver iterations this step"),
    ),
}
FIELD_OF_KEY: dict[tuple[str, str], str] = {
    (topic, key): field for topic, keys in TOPICS.items() for key, field, _ in keys
}

_TIMESTAMP_SCHEMA = {
    "type": "object",
    "title": "time",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
}
_NUMBER = {"type": ["number", "null"]}


def _schema(title: str, properties: dict[str, dict]) -> bytes:
    schema = {
        "type": "object",
        "title": title,
        "properties": {"timestamp": _TIMESTAMP_SCHEMA, **properties},
    }
    return json.dumps(schema).encode()


def _schemas(info: RunInfo) -> dict[str, tuple[str, bytes]]:
    """Schema name and JSON schema of every topic."""
    out = {}
    for topic, keys in TOPICS.items():
        properties = {key: {**_NUMBER, "description": unit} for key, _, unit in keys}
        if topic == "/solver":
            properties["status"] = {"type": "string", "description": "the controller's status of this step"}
        out[topic] = (f"cosim{topic.replace('/', '.')}", _schema(topic, properties))
    plan_array = {"type": "array", "items": _NUMBER}
    out["/plan"] = (
        "cosim.plan",
        _schema(
            "/plan",
            {
                "dt": {"type": "number", "description": "s between plan values"},
                "position": {**plan_array, "description": f"m, N_max + 1 = {info.n_max + 1} values at t + k dt"},
                "current": {**plan_array, "description": f"A, N_max = {info.n_max} values at t + k dt"},
            },
        ),
    )
    out["/run_info"] = ("cosim.run_info", _schema("/run_info", {}))
    out["/summary"] = ("cosim.summary", _schema("/summary", {}))
    return out


def _null_nonfinite(text: str) -> str:
    """JSON has no NaN or inf: write them as null.

    Safe on the formatted templates only: their keys hold no "nan" or "inf", so only the %.17g of a
    non-finite float does.
    """
    if "nan" in text:
        text = text.replace("nan", "null")
    if "inf" in text:
        text = text.replace("-inf", "null").replace("inf", "null")
    return text


def _words(texts: list[bytes]) -> np.ndarray:
    """Four-byte texts as uint32 words, so that a table look-up moves a whole word."""
    return np.frombuffer(b"".join(texts), dtype=np.uint32)


# A plan value is 16 bytes, four words: sign and integer part, point and 3 decimals, 4 decimals,
# 2 decimals with the comma. Values that are not finite are written as null.
_INTEGER = _words([f"{i:>4}".encode() for i in range(1000)] + [f"-{i}".rjust(4).encode() for i in range(1000)])
_DECIMALS_3 = _words([f".{i:03}".encode() for i in range(1000)])
_DECIMALS_4 = _words([f"{i:04}".encode() for i in range(10000)])
_DECIMALS_2 = _words([f"{i:02}, ".encode() for i in range(100)])
_NULL = _words([b"    ", b"    ", b"  nu", b"ll, "])


def _fixed_words(values: np.ndarray) -> np.ndarray | None:
    """The 16-byte texts of `values` (m, k) as (m, 4 k) uint32 words, each value followed by ", ".

    None if a value is 1000 or more in magnitude (beyond the tables).
    """
    finite = np.isfinite(values)
    a = np.where(finite, values, 0.0)
    if a.size and np.abs(a).max() >= 999.9999999995:
        return None
    q = np.rint(np.abs(a) * 1e9).astype(np.int64)
    integer, fraction = np.divmod(q, 1_000_000_000)
    words = np.empty(values.shape + (4,), dtype=np.uint32)
    words[..., 0] = _INTEGER[integer + 1000 * ((a < 0) & (q > 0))]
    words[..., 1] = _DECIMALS_3[fraction // 1_000_000]
    words[..., 2] = _DECIMALS_4[fraction // 100 % 10_000]
    words[..., 3] = _DECIMALS_2[fraction % 100]
    if not finite.all():
        words[~finite] = _NULL
    return words.reshape(values.shape[0], 4 * values.shape[1])


def format_fixed(values: np.ndarray) -> list[bytes]:
    """Each row of `values` as the inside of a JSON array, with 9 decimals, right-aligned in spaces.

    Vectorised with tables of digits: a few microseconds per row of 80 values, where `repr` takes
    40 us. NaN and inf are written as null. Values of 1000 or more in magnitude fall back to `repr`.
    """
    m, k = values.shape
    if k == 0:
        return [b""] * m
    words = _fixed_words(values)
    if words is None:
        return [",".join(repr(v) if np.isfinite(v) else "null" for v in row).encode() for row in values.tolist()]
    return [row.tobytes()[:-2] for row in words]  # without the last ", "


class _ChunkWriter:
    """The MCAP records of one file: header, schemas and channels, zstd chunks, summary, footer."""

    _MESSAGE_HEADER = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish time

    def __init__(self, stream: BinaryIO, index_spool: BinaryIO) -> None:
        """`index_spool`: an empty file, read and written, that keeps the chunk index records until
        `finish` copies them into the summary."""
        self._stream = stream
        self._compressor = zstandard.ZstdCompressor(level=1)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._index_spool = index_spool
        self._metadata_indexes: list = []
        self._pending: list[Schema | Channel] = []  # written at the start of the next chunk
        self._statistics = Statistics(
            attachment_count=0,
            channel_count=0,
            channel_message_counts={},
            chunk_count=0,
            message_count=0,
            message_end_time=0,
            message_start_time=0,
            metadata_count=0,
            schema_count=0,
        )
        stream.write(MAGIC)
        self._write_record(Header(profile="", library=LIBRARY))

    def _write_record(self, record: object) -> int:
        offset = self._stream.tell()
        self._stream.write(_record_bytes(record))
        return offset

    def add_schema(self, name: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding="jsonschema", name=name)
        self._schemas.append(schema)
        self._statistics.schema_count += 1
        self._pending.append(schema)
        return schema.id

    def add_channel(self, topic: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1, topic=topic, message_encoding="json", metadata={}, schema_id=schema_id
        )
        self._channels.append(channel)
        self._statistics.channel_count += 1
        self._statistics.channel_message_counts[channel.id] = 0
        self._pending.append(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        from mcap.records import MetadataIndex

        builder = RecordBuilder()
        Metadata(name=name, metadata=data).write(builder)
        record = builder.end()
        offset = self._stream.tell()
        self._stream.write(record)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(record), name=name))
        self._statistics.metadata_count += 1

    _HEADER = np.dtype(
        [
            ("opcode", "u1"),
            ("length", "<u8"),
            ("channel", "<u2"),
            ("sequence", "<u4"),
            ("log_time", "<u8"),
            ("publish_time", "<u8"),
        ]
    )  # the fixed part of a Message record, 31 bytes
    _INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])

    def write_chunk(self, channels: np.ndarray, log_times: np.ndarray, datas: Sequence[bytes]) -> None:
        """One zstd chunk of messages (in log-time order) and its message indexes; flushes the file.

        Opcodes and records as in the MCAP specification; the message records are packed here, per
        chunk, because the mcap Writer's `add_message` costs about 3 us each.
        """
        n = len(datas)
        if n == 0:
            return
        channels = np.asarray(channels, dtype=np.uint16)
        log_times = np.asarray(log_times, dtype=np.uint64)
        lengths = np.fromiter(map(len, datas), dtype=np.uint64, count=n)
        headers = np.empty(n, dtype=self._HEADER)
        headers["opcode"] = Opcode.MESSAGE
        headers["length"] = lengths + 22
        headers["channel"] = channels
        headers["sequence"] = 0
        headers["log_time"] = log_times
        headers["publish_time"] = log_times
        raw = memoryview(headers.tobytes())
        parts: list = [None] * (2 * n)
        parts[0::2] = [raw[i : i + 31] for i in range(0, 31 * n, 31)]
        parts[1::2] = datas
        # Schemas and channels go inside the first chunk, as the mcap Writer does: the recovery of a
        # truncated file (`rerun mcap check --recover`) only finds them there.
        builder = RecordBuilder()
        for record in self._pending:
            record.write(builder)
        self._pending.clear()
        prefix = builder.end()
        records = prefix + b"".join(parts)
        offsets = np.full(n, len(prefix), dtype=np.uint64)
        np.cumsum(lengths[:-1] + 31, out=offsets[1:])
        offsets[1:] += len(prefix)
        compressed = self._compressor.compress(records)
        start, end = int(log_times.min()), int(log_times.max())
        builder = RecordBuilder()
        Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=start,
            message_end_time=end,
            uncompressed_crc=zlib.crc32(records),
            uncompressed_size=len(records),
        ).write(builder)
        chunk_bytes = builder.end()
        chunk_offset = self._stream.tell()
        self._stream.write(chunk_bytes)
        index_offsets: dict[int, int] = {}
        index_parts: list[bytes] = []
        position = chunk_offset + len(chunk_bytes)
        counts = self._statistics.channel_message_counts
        for channel in np.unique(channels).tolist():
            mine = channels == channel
            entries = np.empty(int(mine.sum()), dtype=self._INDEX_ENTRY)
            entries["log_time"] = log_times[mine]
            entries["offset"] = offsets[mine]
            body = entries.tobytes()
            record = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(body), channel, len(body)) + body
            index_offsets[channel] = position
            position += len(record)
            index_parts.append(record)
            counts[channel] += entries.size
        index_bytes = b"".join(index_parts)
        self._stream.write(index_bytes)
        index = ChunkIndex(
            message_start_time=start,
            message_end_time=end,
            chunk_start_offset=chunk_offset,
            chunk_length=len(chunk_bytes),
            message_index_offsets=index_offsets,
            message_index_length=len(index_bytes),
            compression="zstd",
            compressed_size=len(compressed),
            uncompressed_size=len(records),
        )
        self._index_spool.write(_record_bytes(index))
        stats = self._statistics
        stats.message_start_time = start if stats.message_count == 0 else min(start, stats.message_start_time)
        stats.message_end_time = max(end, stats.message_end_time)
        stats.message_count += n
        stats.chunk_count += 1
        self._stream.flush()

    def finish(self) -> None:
        """Data end, the summary section (schemas, channels, statistics, the spooled chunk index,
        metadata index, summary offsets), footer, magic."""
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._stream.tell()
        crc = 0
        offsets: list[SummaryOffset] = []

        def group(opcode: int, parts: list[bytes] | BinaryIO) -> None:
            nonlocal crc
            group_start = self._stream.tell()
            if isinstance(parts, list):
                for part in parts:
                    crc = zlib.crc32(part, crc)
                    self._stream.write(part)
            else:  # the spool, copied in blocks
                parts.seek(0)
                while block := parts.read(1 << 20):
                    crc = zlib.crc32(block, crc)
                    self._stream.write(block)
            length = self._stream.tell() - group_start
            if length:
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=group_start, group_length=length))

        self._index_spool.flush()
        group(Opcode.SCHEMA, [_record_bytes(r) for r in self._schemas])
        group(Opcode.CHANNEL, [_record_bytes(r) for r in self._channels])
        group(Opcode.STATISTICS, [_record_bytes(self._statistics)])
        group(Opcode.CHUNK_INDEX, self._index_spool)
        group(Opcode.METADATA_INDEX, [_record_bytes(r) for r in self._metadata_indexes])
        summary_offset_start = self._stream.tell()
        for offset in offsets:
            record = _record_bytes(offset)
            crc = zlib.crc32(record, crc)
            self._stream.write(record)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc)
        self._write_record(
            Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)
        )
        self._stream.write(MAGIC)
        self._stream.flush()


def _record_bytes(record: object) -> bytes:
    builder = RecordBuilder()
    record.write(builder)  # type: ignore[attr-defined]
    return builder.end()


class McapRecorder:
    """Writes the run to an MCAP file of JSON messages, one chunk per batch of samples."""

    def __init__(self, path: Path, info: RunInfo, *, flush_period_s: float = FLUSH_PERIOD_S) -> None:
        self.path = Path(path)
        self.info = info
        self._buffer = SampleBuffer(info, flush_period_s)
        self._samples = 0
        self._closed = False
        self._files = contextlib.ExitStack()  # closed in close()
        try:
            self._file = self._files.enter_context(open(self.path, "wb"))
            # The chunk index until close: unnamed (unlinked at once where the system allows), so a
            # process that dies leaves none behind.
            spool = tempfile.TemporaryFile(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".index")
            self._writer = _ChunkWriter(self._file, self._files.enter_context(spool))
            self._channel: dict[str, int] = {}
            for topic, (name, schema) in _schemas(info).items():
                self._channel[topic] = self._writer.add_channel(topic, self._writer.add_schema(name, schema))
            self._sample_template_text = self._sample_template()
            self._sample_channels = np.array(
                [self._channel[t] for t in (*self._SCALAR_TOPICS, "/plan")], dtype=np.uint16
            )
            self._status_cache: dict[str, bytes] = {}
            self._dt_json = repr(float(info.dt)).encode()
            run_info = {
                "scenario": info.scenario,
                "controller": info.controller,
                "dt": info.dt,
                "fmu": info.fmu,
                "n_max": info.n_max,
                "scenario_toml": info.scenario_toml,
            }
            self._writer.add_metadata("run_info", {key: str(value) for key, value in run_info.items()})
            self._write_json("/run_info", 0, run_info)
        except BaseException:
            self._files.close()
            raise

    # The JSON of all scalar topics of one sample comes from one %-format: the integer seconds and
    # nanoseconds of the timestamp, then each key's value with 17 significant digits, which read back
    # as the same float64 (at half the cost of %r). /solver comes last; its status is added after.
    _SCALAR_TOPICS = ("/position", "/current", "/disturbance", "/horizon", "/solver")

    @classmethod
    def _sample_template(cls) -> str:
        bodies = []
        for topic in cls._SCALAR_TOPICS:
            keys = "".join(f',"{key}":%.17g' for key, _, _ in TOPICS[topic])
            bodies.append('{"timestamp":{"sec":%d,"nsec":%d}' + keys + ("" if topic == "/solver" else "}"))
        return "\x00".join(bodies)

    def _write_json(self, topic: str, time_ns: int, body: dict) -> None:
        message = {"timestamp": {"sec": time_ns // 1_000_000_000, "nsec": time_ns % 1_000_000_000}, **json_safe(body)}
        self._writer.write_chunk([self._channel[topic]], [time_ns], [json.dumps(message).encode()])

    def sample(self, t: float, s: Signals) -> None:
        if self._closed:
            raise RecorderError(f"McapRecorder({self.path}): sample after close")
        if self._buffer.append(t, s):
            self._write(self._buffer.take())

    def _status_json(self, status: str) -> bytes:
        text = self._status_cache.get(status)
        if text is None:
            text = self._status_cache[status] = b',"status":' + json.dumps(status).encode() + b"}"
        return text

    def _encode(self, batch: Batch) -> list[bytes]:
        """The JSON messages of the batch: per sample, one per topic in `self._topics` order."""
        n = len(batch)
        sec, nsec = np.divmod(batch.time_ns, 1_000_000_000)
        columns = []
        for topic in self._SCALAR_TOPICS:
            columns += [sec, nsec] + [batch.field(field) for _, field, _ in TOPICS[topic]]
        rows = np.vstack(columns).T.tolist()
        template = self._sample_template_text
        text = _null_nonfinite("\x00".join([template % tuple(row) for row in rows]))
        messages = text.encode().split(b"\x00")
        k = len(self._SCALAR_TOPICS)
        status = self._status_json
        messages[k - 1 :: k] = [body + status(s) for body, s in zip(messages[k - 1 :: k], batch.status)]
        # /plan: the timestamp again, dt, and the plans as fixed-point arrays
        p_len, c_len = batch.plan_position.shape[1], batch.plan_current.shape[1]
        words = _fixed_words(np.hstack([batch.plan_position, batch.plan_current])) if p_len and c_len else None
        if words is not None:
            raw = memoryview(words.tobytes())
            row = 16 * (p_len + c_len)
            plans = [
                (raw[i * row : i * row + 16 * p_len - 2], raw[i * row + 16 * p_len : (i + 1) * row - 2])
                for i in range(n)
            ]
        else:
            plans = list(zip(format_fixed(batch.plan_position), format_fixed(batch.plan_current)))
        plan_messages = [
            b'{"timestamp":{"sec":%d,"nsec":%d},"dt":%s,"position":[%b],"current":[%b]}'
            % (s_, ns_, self._dt_json, p, c)
            for s_, ns_, (p, c) in zip(sec.tolist(), nsec.tolist(), plans)
        ]
        out: list[bytes] = []
        for i in range(n):
            out += messages[k * i : k * (i + 1)]
            out.append(plan_messages[i])
        return out

    def _write(self, batch: Batch | None) -> None:
        if batch is None:
            return
        self._samples += len(batch)
        datas = self._encode(batch)
        channels = np.tile(self._sample_channels, len(batch))
        log_times = np.repeat(batch.time_ns, len(self._sample_channels))
        self._writer.write_chunk(channels, log_times, datas)

    def close(self, summary: dict | None = None, error: str | None = None) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._write(self._buffer.take())
            last_ns = int(time_to_ns(self._buffer.last_t)) if self._samples else 0
            self._write_json("/summary", last_ns, {"summary": summary, "error": error, "samples": self._samples})
            self._writer.finish()
        finally:
            self._files.close()
