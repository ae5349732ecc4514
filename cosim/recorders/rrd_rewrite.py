"""The closed .rrd file written again, with the RRD footer and fewer, larger chunks.

A file sink that writes the RRD footer keeps a row of its manifest in memory for every chunk written,
until the end, so memory would grow with the length of the run. The recorder therefore writes the run
without a footer, as any file is until its end, and on close `write_indexed` writes the file again
with one: the same chunks read back one by one, those of each entity merged up to the SDK's live
compaction limits, so the closed file has far fewer chunks, a small footer and fewer bytes. Memory
while it runs is bounded by the merge limits, whatever the length of the run.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from pathlib import Path

import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk, RrdReader

from cosim.recorders.base import RecorderError
from cosim.recorders.repair import rrd_complete_prefix
from cosim.recorders.rrd_layout import APPLICATION_ID, TIMELINE, default_blueprint
from cosim.recorders.rrd_sink import CLOSE_TIMEOUT_S, GIVEN_UP_WAIT_S, within

# The SDK's compaction limits for the viewer (rerun.chunk.OptimizationProfile.LIVE): merged chunks
# of an entity stay below both.
_MERGE_MAX_ROWS = 4096
_MERGE_MAX_BYTES = 384 * 1024
# Chunks sent between two flushes of the rewriting stream: bounds what waits in its queue.
_MERGE_FLUSH_EVERY = 256


class ChunkMerger:
    """Sends chunks to `rec`, those of one entity and schema on `TIMELINE` alone concatenated in time
    order up to `_MERGE_MAX_ROWS` rows and about `_MERGE_MAX_BYTES`; other chunks (static ones, those
    on other timelines too or not sorted in time) are sent as they are."""

    def __init__(self, rec: rr.RecordingStream) -> None:
        self._rec = rec
        self._groups: dict[str, _Group] = {}
        self._sent = 0

    def add(self, chunk: Chunk) -> None:
        if chunk.is_static or chunk.timeline_names != [TIMELINE]:
            self._send(chunk)
            return
        batch = chunk.to_record_batch()
        time_field = batch.schema.field(TIMELINE)
        if batch.num_rows == 0 or (time_field.metadata or {}).get(b"rerun:is_sorted") != b"true":
            self._send(chunk)
            return
        times = batch.column(TIMELINE).view(pa.int64()).to_numpy()
        entity = chunk.entity_path
        group = self._groups.get(entity)
        if group is not None and not group.takes(batch, int(times[0])):
            self._emit(entity)
            group = None
        if group is None:
            self._groups[entity] = _Group(batch, int(times[-1]))
        else:
            group.append(batch, int(times[-1]))

    def _emit(self, entity: str) -> None:
        batches = self._groups.pop(entity).batches
        (chunk,) = Chunk.from_record_batch(batches[0] if len(batches) == 1 else pa.concat_batches(batches))
        self._send(chunk)

    def _send(self, chunk: Chunk) -> None:
        self._rec.send_chunks(chunk)
        self._sent += 1
        if self._sent % _MERGE_FLUSH_EVERY == 0:
            self._rec.flush(timeout_sec=CLOSE_TIMEOUT_S)  # RuntimeError on a timeout or a failure

    def finish(self) -> None:
        """Send what is still merging."""
        for entity in list(self._groups):
            self._emit(entity)


class _Group:
    """The record batches of one entity being merged: all of the first one's schema and chunk id
    (its row ids are kept; the chunk itself is not written), in time order."""

    def __init__(self, first: pa.RecordBatch, last_time: int) -> None:
        self.batches = [first]
        self.rows = first.num_rows
        self.max_rows = max(1, min(_MERGE_MAX_ROWS, _MERGE_MAX_BYTES * first.num_rows // max(1, first.nbytes)))
        self.last_time = last_time

    def takes(self, batch: pa.RecordBatch, first_time: int) -> bool:
        return (
            first_time >= self.last_time
            and self.rows + batch.num_rows <= self.max_rows
            and batch.schema.equals(self.batches[0].schema, check_metadata=False)
        )

    def append(self, batch: pa.RecordBatch, last_time: int) -> None:
        self.batches.append(batch.replace_schema_metadata(self.batches[0].schema.metadata))
        self.rows += batch.num_rows
        self.last_time = last_time


def write_indexed(path: Path, recording_id: str, target: Path | None = None, summary: str | None = None) -> None:
    """Write the footer-less recording `path` again, with the RRD footer and merged chunks
    (`ChunkMerger`), and the default blueprint; the new file replaces `target` (default: `path`) once
    complete, so a failure leaves the readable file without footer. `summary`: a `run/summary`
    document to add (for a recording whose run died before it wrote its own). RecorderError when the
    new file is not whole (a full disk) or the SDK's stream does not end in time (cosim.recorders.rrd_sink)."""
    target = path if target is None else target
    partial = target.with_name(f".{target.name}.indexing")
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id, send_properties=False)
    try:
        _bounded(f"opening {partial}", lambda: rec.save(partial, default_blueprint=default_blueprint()))
        merger = ChunkMerger(rec)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="RRD file has no footer")
            for chunk in RrdReader(path).stream():
                merger.add(chunk)
        merger.finish()
        if summary is not None:
            rec.log("run/summary", rr.TextDocument(summary, media_type="text/plain"), static=True)
        rec.flush(timeout_sec=CLOSE_TIMEOUT_S)
        _bounded(f"ending {partial}", rec.disconnect)
        if not rrd_complete_prefix(partial)[1]:  # the SDK's writer only logs a failed write (a full disk)
            raise _Failed("the new file was cut off: its writer stopped")
        os.replace(partial, target)
    except BaseException as exc:
        within(GIVEN_UP_WAIT_S, rec.disconnect)
        partial.unlink(missing_ok=True)
        if isinstance(exc, RuntimeError | _Failed):  # RuntimeError: the SDK's flush timed out or failed
            raise RecorderError(
                f"writing {target} again with its footer failed ({exc}); it is left as it was"
            ) from None
        raise


class _Failed(Exception):
    """The file written again is not whole."""


def _bounded(what: str, call: Callable[[], object]) -> None:
    """`call()` (an SDK call without a timeout) waited for at most CLOSE_TIMEOUT_S; what it raises, raised."""
    ended, raised = within(CLOSE_TIMEOUT_S, call)
    if raised is not None:
        raise raised
    if not ended:
        raise _Failed(f"{what} did not end within {CLOSE_TIMEOUT_S:g} s")
