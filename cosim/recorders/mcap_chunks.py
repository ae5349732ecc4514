"""The MCAP file itself: a small writer of its records, messages packed per chunk.

The `mcap` package's Writer costs about 3 us per message, too much for six messages per control
sample, so the records (of the `mcap` package) are written here: header, schemas and channels, one
zstd chunk per batch with its message indexes, flushed to the file so that a process that dies
loses at most the batch in progress, and on close the summary section and the footer. The chunk
index of the summary (one record per chunk) is spooled to a file as it is written and copied into
the summary on close, so that memory stays flat however long the run.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from typing import Any, BinaryIO, Protocol

import numpy as np
import numpy.typing as npt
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
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "cosim recorders (mcap records)"


class ChunkWriter:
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
        self._metadata_indexes: list[MetadataIndex] = []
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

    def _write_record(self, record: _Record) -> int:
        offset = self._stream.tell()
        self._stream.write(record_bytes(record))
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
        record = record_bytes(Metadata(name=name, metadata=data))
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

    def write_chunk(self, channels: npt.ArrayLike, log_times: npt.ArrayLike, datas: Sequence[bytes]) -> None:
        """One zstd chunk of messages (in log-time order) and its message indexes; flushes the file.

        Opcodes and records as in the MCAP specification; the message records are packed here, per
        chunk, because the mcap Writer's `add_message` costs about 3 us each.
        """
        n = len(datas)
        if n == 0:
            return
        channel_of = np.asarray(channels, dtype=np.uint16)
        times = np.asarray(log_times, dtype=np.uint64)
        lengths = np.fromiter(map(len, datas), dtype=np.uint64, count=n)
        headers = np.empty(n, dtype=self._HEADER)
        headers["opcode"] = Opcode.MESSAGE
        headers["length"] = lengths + 22
        headers["channel"] = channel_of
        headers["sequence"] = 0
        headers["log_time"] = times
        headers["publish_time"] = times
        raw = memoryview(headers.tobytes())
        parts: list[Any] = [None] * (2 * n)  # header, data, header, ...
        parts[0::2] = [raw[i : i + 31] for i in range(0, 31 * n, 31)]
        parts[1::2] = datas
        # Schemas and channels go inside the first chunk, as the mcap Writer does: the recovery of a
        # truncated file (`rerun mcap check --recover`) only finds them there.
        prefix = record_bytes(*self._pending)
        self._pending.clear()
        records = prefix + b"".join(parts)
        offsets = np.full(n, len(prefix), dtype=np.uint64)
        np.cumsum(lengths[:-1] + 31, out=offsets[1:])
        offsets[1:] += len(prefix)
        compressed = self._compressor.compress(records)
        start, end = int(times.min()), int(times.max())
        chunk_bytes = record_bytes(
            Chunk(
                compression="zstd",
                data=compressed,
                message_start_time=start,
                message_end_time=end,
                uncompressed_crc=zlib.crc32(records),
                uncompressed_size=len(records),
            )
        )
        chunk_offset = self._stream.tell()
        self._stream.write(chunk_bytes)
        index_offsets: dict[int, int] = {}
        index_parts: list[bytes] = []
        position = chunk_offset + len(chunk_bytes)
        counts = self._statistics.channel_message_counts
        for channel in np.unique(channel_of).tolist():
            mine = channel_of == channel
            entries = np.empty(int(mine.sum()), dtype=self._INDEX_ENTRY)
            entries["log_time"] = times[mine]
            entries["offset"] = offsets[mine]
            body = entries.tobytes()
            index_record = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(body), channel, len(body)) + body
            index_offsets[channel] = position
            position += len(index_record)
            index_parts.append(index_record)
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
        self._index_spool.write(record_bytes(index))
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
        group(Opcode.SCHEMA, [record_bytes(r) for r in self._schemas])
        group(Opcode.CHANNEL, [record_bytes(r) for r in self._channels])
        group(Opcode.STATISTICS, [record_bytes(self._statistics)])
        group(Opcode.CHUNK_INDEX, self._index_spool)
        group(Opcode.METADATA_INDEX, [record_bytes(r) for r in self._metadata_indexes])
        summary_offset_start = self._stream.tell()
        for offset in offsets:
            record = record_bytes(offset)
            crc = zlib.crc32(record, crc)
            self._stream.write(record)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc)
        self._write_record(
            Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)
        )
        self._stream.write(MAGIC)
        self._stream.flush()


class _Record(Protocol):
    """A record of the `mcap` package."""

    def write(self, stream: RecordBuilder) -> None: ...


class _Built(Protocol):
    """`RecordBuilder` with the type of what it built (the `mcap` package leaves it out)."""

    def end(self) -> bytes: ...


def record_bytes(*records: _Record) -> bytes:
    """Records of the `mcap` package, serialised one after the other."""
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    built: _Built = builder
    return built.end()
