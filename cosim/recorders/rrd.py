"""The Rerun recorder: one .rrd file per run, with its default blueprint stored in the file.

What the file holds (entities, series, blueprint) is `rrd_layout`'s. All signals of a batch
(`RRD_FLUSH_PERIOD_S`, 1 s simulated) go to Rerun as one Arrow record batch, which becomes one chunk
per entity. The SDK's costs are per chunk, which is why the series of a panel share one entity
rather than one entity per series. The recording stream's file sink writes each batch soon after;
the stream is flushed every `_FLUSH_EVERY_BATCHES` batches and on close. The run is written without
the RRD footer, and close() writes the file again with it (`rrd_rewrite`).

No call into the SDK may hold the run up (`rrd_sink`: where the SDK waits without a bound): every
flush has a timeout, and opening the file and its end are waited for a bounded time. A stream whose
flush times out or fails is given up: nothing more is sent to it (a call could then block), the run
goes on, and close() raises a one-line `RecorderError` saying the Rerun log may be incomplete; the
MCAP log and the summary are written as ever.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk

from cosim.jsonsafe import json_safe
from cosim.recorders.base import RRD_FLUSH_PERIOD_S, Batch, BufferedRecorder, RecorderError
from cosim.recorders.rrd_layout import (
    APPLICATION_ID,
    FIELDS_OF_ENTITY,
    PANELS,
    PLAN_COLOURS,
    PLAN_ENTITIES,
    SERIES,
    TIMELINE,
    default_blueprint,
)
from cosim.recorders.rrd_rewrite import write_indexed
from cosim.recorders.rrd_sink import CLOSE_TIMEOUT_S, FLUSH_TIMEOUT_S, GIVEN_UP_WAIT_S, within
from cosim.signals import RunInfo

__all__ = [
    "FIELDS_OF_ENTITY",
    "PANELS",
    "PLAN_ENTITIES",
    "SERIES",
    "TIMELINE",
    "RerunRecorder",
    "default_blueprint",
]


def _scalar_field(entity: str) -> pa.Field:
    return pa.field(
        entity,
        pa.list_(pa.float64()),
        metadata={
            b"rerun:entity_path": entity.encode(),
            b"rerun:archetype": b"rerun.archetypes.Scalars",
            b"rerun:component": b"Scalars:scalars",
            b"rerun:component_type": b"rerun.components.Scalar",
            b"rerun:kind": b"data",
        },
    )


def _tensor_field(entity: str) -> pa.Field:
    return pa.field(
        entity,
        _TENSOR_LIST,
        metadata={
            b"rerun:entity_path": entity.encode(),
            b"rerun:archetype": b"rerun.archetypes.BarChart",
            b"rerun:component": b"BarChart:values",
            b"rerun:component_type": b"rerun.components.TensorData",
            b"rerun:kind": b"data",
        },
    )


_TIME_FIELD = pa.field(
    TIMELINE, pa.duration("ns"), metadata={b"rerun:kind": b"index", b"rerun:index_name": TIMELINE.encode()}
)
_TENSOR_LIST: pa.DataType = next(iter(rr.BarChart.columns(values=[np.zeros(1)]))).as_arrow_array().type
_TENSOR_STRUCT: pa.StructType = _TENSOR_LIST.value_type
_TENSOR_UNION: pa.UnionType = _TENSOR_STRUCT.field("buffer").type
_F32_CODE = 10  # the F32 member of TensorBuffer: plans are for viewing, float32 halves the file
_SCHEMA = pa.schema(
    [_TIME_FIELD]
    + [_scalar_field(entity) for entity, _ in PANELS]
    + [_tensor_field(entity) for entity in PLAN_ENTITIES]
)
# Batches between two blocking flushes of the stream. The file sink writes each batch soon after it
# is sent anyway; flushing costs about a millisecond, so it is done every few seconds only. Each waits
# at most FLUSH_TIMEOUT_S (cosim.recorders.rrd_sink: why, and the SDK's other waits).
_FLUSH_EVERY_BATCHES = 10


_EMPTY_UNION_CHILDREN = tuple(pa.array([], type=_TENSOR_UNION.field(i).type) for i in range(_TENSOR_UNION.num_fields))


def _per_row(values: list[np.ndarray]) -> pa.ListArray:
    """A column of `len(values)`-element lists, one per row: the entity's series at each sample.

    Builds a new array: arrow would share the memory, which the sample buffer reuses while the
    recording stream may still be encoding the chunk.
    """
    k, n = len(values), values[0].shape[0]
    flat = np.stack(values, axis=1).reshape(-1)  # row-major: the k values of row 0, then of row 1, ...
    return pa.ListArray.from_arrays(pa.array(np.arange(0, (n + 1) * k, k, dtype=np.int32)), pa.array(flat))


def _tensors(rows: np.ndarray) -> pa.ListArray:
    """A column with one 1-D float32 tensor per row (the arrow layout of rerun's TensorData)."""
    n, k = rows.shape
    per_row = pa.array(np.arange(n + 1, dtype=np.int32))
    shape = pa.ListArray.from_arrays(
        per_row, pa.array(np.full(n, k, dtype=np.uint64)), type=_TENSOR_STRUCT.field("shape").type
    )
    names = pa.nulls(n, _TENSOR_STRUCT.field("names").type)
    f32 = pa.ListArray.from_arrays(
        pa.array(np.arange(0, (n + 1) * k, k, dtype=np.int32)),
        pa.array(rows.reshape(-1).astype(np.float32)),  # a copy, as in _per_row
        type=_TENSOR_UNION.field(_F32_CODE).type,
    )
    children = list(_EMPTY_UNION_CHILDREN)
    children[_F32_CODE] = f32
    buffer = pa.Array.from_buffers(
        _TENSOR_UNION,
        n,
        [None, pa.py_buffer(np.full(n, _F32_CODE, dtype=np.int8)), pa.py_buffer(np.arange(n, dtype=np.int32))],
        children=children,
    )
    tensors = pa.StructArray.from_arrays([shape, names, buffer], fields=list(_TENSOR_STRUCT))
    return pa.ListArray.from_arrays(per_row, tensors, type=_TENSOR_LIST)


class RerunRecorder(BufferedRecorder):
    """Writes the run to a Rerun .rrd file on its own recording stream (never the global one)."""

    def __init__(
        self,
        path: Path,
        info: RunInfo,
        *,
        flush_period_s: float = RRD_FLUSH_PERIOD_S,
        flush_timeout_s: float = FLUSH_TIMEOUT_S,
        close_timeout_s: float = CLOSE_TIMEOUT_S,
    ) -> None:
        super().__init__(path, info, flush_period_s)
        self._flush_timeout_s = flush_timeout_s
        self._close_timeout_s = close_timeout_s
        self._given_up: str | None = None  # why nothing more is sent to the stream (None: everything is)
        self._last_status: str | None = None
        self._batches = 0
        self._recording_id = str(uuid.uuid4())
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=self._recording_id, send_properties=True)
        self._open()
        if self._given_up is None:
            self._write_header()

    def _open(self) -> None:
        """The file sink, waited for at most the flush timeout: save() waits for the new sink's first
        flush without a bound. Its errors (a file that cannot be created) are raised here."""
        rec, path, blueprint = self._rec, self.path, default_blueprint()
        with _quiet_stderr():  # the SDK warns that a file without footer is slower to seek; close() writes one
            ended, raised = within(
                self._flush_timeout_s, lambda: rec.save(path, default_blueprint=blueprint, write_footer=False)
            )
        if raised is not None:
            raise raised
        if not ended:
            self._given_up = f"opening it did not end within {self._flush_timeout_s:g} s"

    def _write_header(self) -> None:
        rec, info = self._rec, self.info
        rec.send_recording_name(f"{info.scenario} / {info.controller}")
        rec.send_property(
            "run",
            rr.AnyValues(
                scenario=info.scenario, controller=info.controller, dt=info.dt, fmu=info.fmu, n_max=info.n_max
            ),
        )
        if info.scenario_toml:
            rec.log(
                "run/scenario",
                rr.TextDocument(f"```toml\n{info.scenario_toml}\n```", media_type="text/markdown"),
                static=True,
            )
        for entity, series in PANELS:
            lines = rr.SeriesLines(
                colors=[c for _, _, c in series], names=[n for _, n, _ in series], widths=[1.5] * len(series)
            )
            rec.log(entity, lines, static=True)
        for entity, n in zip(PLAN_ENTITIES, (info.n_max + 1, info.n_max), strict=True):
            colour = PLAN_COLOURS[entity]
            # Static abscissa, colour and width only: static values would hide the plans of every step.
            # (The SDK's BarChart wants values, so they are built and left out.)
            chart = rr.BarChart(np.zeros(n), abscissa=np.arange(n) * info.dt, color=colour, widths=[0.8 * info.dt])
            batches = [
                b for b in chart.as_component_batches() if b.component_descriptor().component != "BarChart:values"
            ]
            rec.log(entity, batches, static=True)
        self._flush(0.0)

    def _flush(self, t: float) -> None:
        """Flush the stream, waiting at most the flush timeout. A timeout or a failure (the SDK raises
        RuntimeError for both) gives the stream up: a further call could block for good."""
        start = time.monotonic()
        try:
            self._rec.flush(timeout_sec=self._flush_timeout_s)
        except RuntimeError as exc:
            self._given_up = f"its flush at t = {t:g} s failed after {time.monotonic() - start:.1f} s: {exc}"

    def _write(self, batch: Batch) -> None:
        if self._given_up is not None:
            return
        self._batches += 1
        time = pa.array(batch.time_ns.astype("timedelta64[ns]"))
        columns = (
            [time]
            + [_per_row([batch.field(field) for field, _, _ in series]) for _, series in PANELS]
            + [_tensors(batch.plan_position), _tensors(batch.plan_current)]
        )
        self._rec.send_chunks(
            Chunk.from_record_batch(pa.RecordBatch.from_arrays(columns, schema=_SCHEMA), index=TIMELINE)
        )
        self._write_status_changes(batch)
        if self._batches % _FLUSH_EVERY_BATCHES == 0:
            self._flush(float(batch.time_ns[-1]) * 1e-9)

    def _write_status_changes(self, batch: Batch) -> None:
        changed = []
        for i, status in enumerate(batch.status):
            if status != self._last_status:
                changed.append(i)
                self._last_status = status
        if changed:
            self._rec.send_columns(
                "solver/status",
                indexes=[rr.TimeColumn(TIMELINE, duration=batch.time_ns[changed].astype("timedelta64[ns]"))],
                columns=rr.TextLog.columns(text=[batch.status[i] for i in changed]),
            )

    def _write_end(self, summary: dict[str, Any] | None, error: str | None) -> None:
        if self._given_up is not None:
            return
        document = {"summary": json_safe(summary), "error": error, "samples": self._samples}
        self._rec.log(
            "run/summary", rr.TextDocument(json.dumps(document, indent=2), media_type="text/plain"), static=True
        )
        if error is not None:
            last = self._buffer.last_t if self._samples else 0.0
            self._rec.set_time(TIMELINE, duration=np.timedelta64(int(round(last * 1e9)), "ns"))
            self._rec.log("run/events", rr.TextLog(f"run failed: {error}", level=rr.TextLogLevel.ERROR))

    def _release(self) -> None:
        """The last flush and the end of the file, in a thread waited for a bounded time: the SDK's
        disconnect() has no timeout. A thread that does not end keeps the stream (its Python object
        must outlive the process: freeing it disconnects it, which would block)."""
        rec, last = self._rec, self._buffer.last_t if self._samples else 0.0
        given_up = self._given_up is not None
        timeout = None if given_up else self._close_timeout_s
        errors: list[str] = []
        with _quiet_stderr():  # a broken sink's complaints from Rust: close() says it in one line
            ended, _ = within(
                GIVEN_UP_WAIT_S if given_up else self._close_timeout_s, lambda: _finish(rec, timeout, errors)
            )
        if not given_up and not ended:
            self._given_up = f"its last flush at t = {last:g} s did not end within {self._close_timeout_s:g} s"
        elif not given_up and errors:
            self._given_up = f"its last flush at t = {last:g} s failed: {errors[0]}"

    def _complete(self) -> None:
        if self._given_up is not None:
            raise RecorderError(f"the Rerun log {self.path} may be incomplete: {self._given_up}")
        with _quiet_stderr():  # as in _release: a failure is the RecorderError it raises
            write_indexed(self.path, self._recording_id)


def _finish(rec: rr.RecordingStream, timeout_s: float | None, errors: list[str]) -> None:
    """The last flush (none if `timeout_s` is None: the stream was given up) and the end of the file."""
    if timeout_s is not None:
        try:
            rec.flush(timeout_sec=timeout_s)
        except RuntimeError as exc:  # a timeout or a failure
            errors.append(str(exc))
    rec.disconnect()


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Standard error (file descriptor 2) to /dev/null for the duration: the Rerun SDK warns from
    Rust, which no Python filter reaches, and only RUST_LOG set before it is imported would. What
    other threads write to stderr meanwhile is lost: about a millisecond (save(), close()), up to their
    timeouts with a stuck file sink."""
    sys.stderr.flush()
    saved = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)
