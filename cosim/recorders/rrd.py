"""The Rerun recorder: one .rrd file per run, with its default blueprint stored in the file.

Entities (timeline `sim_time`, simulated seconds), one per panel; each logs `rr.Scalars` with one
value per series and row, named and coloured by a static `rr.SeriesLines` (see `PANELS`):
- `motion_time`: the motion time T still to go (Fig. 4a)
- `position`: reference, measured, true (Fig. 4b); `velocity`
- `current`: applied, u_min, u_max, target u_ref (Fig. 4c)
- `error`: reference - true position, reference - measurement (Fig. 4d)
- `disturbance`: acting, estimate (Fig. 5 and 6)
- `horizon`: N, K*; `solver`: solve time (s), QPs, iterations; `solver/status` (text, when it changes)
- `plan/position`, `plan/current`: the controller's plan at each step, as bar charts (float32) over
  the time ahead k * dt
- `run/scenario`, `run/summary` (static documents), `run/events` (the error of a failed run)

All signals of a batch (`RRD_FLUSH_PERIOD_S`, 1 s simulated) go to Rerun as one Arrow record
batch, which becomes one chunk per entity: ten chunks per batch. The SDK's costs are per chunk
(about 80 us of CPU each), which is why the series of a panel share one entity rather than one
entity per series (20 chunks a batch before). The recording stream's file sink writes each batch
soon after; the stream is flushed (about 1 ms) every `_FLUSH_EVERY_BATCHES` batches and on close.

Memory: a file sink that writes the RRD footer keeps a row of its manifest in memory for every chunk
written, until the end (about 0.8 kB a chunk with these components: 8 MiB per 1000 s simulated,
rerun-io/rerun#12623). So the run is written without a footer, as any file is until its end, and
close() writes the file again with one (`_write_indexed`): the same chunks read back one by one,
those of each entity merged up to the SDK's live compaction limits (4096 rows, 384 KiB), so the
closed file has about 1300 chunks per simulated hour instead of 36 000, a footer that small, and
30 % fewer bytes. That takes about 1 s per 1000 s simulated (0.1 ms a chunk read) and, while it
runs, some 20-30 MiB more memory, the same for a run of 5 minutes or an hour.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import uuid
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import Chunk, RrdReader

from cosim.jsonsafe import json_safe
from cosim.recorders.base import RRD_FLUSH_PERIOD_S, Batch, RecorderError, SampleBuffer
from cosim.signals import RunInfo, Signals

TIMELINE = "sim_time"
APPLICATION_ID = "cosim"

_GREY = (150, 150, 150)
_BLUE = (31, 119, 180)
_ORANGE = (255, 127, 14)
_GREEN = (44, 160, 44)
_RED = (214, 39, 40)
_PURPLE = (148, 103, 189)

# The plotted signals, one entity per panel: each entity logs `rr.Scalars` with one value per series
# and row (its series names and colours are logged once, statically, as `rr.SeriesLines`).
# (entity path, ((field of Signals or derived, series name, colour), ...))
PANELS: tuple[tuple[str, tuple[tuple[str, str, tuple[int, int, int]], ...]], ...] = (
    ("motion_time", (("motion_time_remaining", "motion time remaining T (s)", _BLUE),)),
    (
        "position",
        (
            ("position_ref", "reference y_ref (m)", _GREY),
            ("position_measured", "measured y (m)", _ORANGE),
            ("position_true", "true position (m)", _BLUE),
        ),
    ),
    (
        "current",
        (
            ("current", "applied current u (A)", _BLUE),
            ("current_min", "u_min (A)", _RED),
            ("current_max", "u_max (A)", _RED),
            ("current_target", "target u_ref (A)", _GREEN),
        ),
    ),
    ("error", (("error", "y_ref - true position (m)", _BLUE), ("error_measured", "y_ref - measured (m)", _ORANGE))),
    (
        "disturbance",
        (
            ("disturbance_acting", "acting disturbance d (A)", _RED),
            ("disturbance_estimate", "estimated disturbance d^ (A)", _BLUE),
        ),
    ),
    ("horizon", (("horizon", "horizon N", _BLUE), ("k_star", "K* (samples to arrival)", _ORANGE))),
    (
        "solver",
        (
            ("solve_time_s", "controller time (s)", _BLUE),
            ("qps", "QPs per step", _ORANGE),
            ("iterations", "solver iterations", _GREEN),
        ),
    ),
    ("velocity", (("velocity", "velocity (m/s)", _BLUE),)),
)
# (field, entity path, series name, colour), one per series
SERIES: tuple[tuple[str, str, str, tuple[int, int, int]], ...] = tuple(
    (field, entity, name, colour) for entity, series in PANELS for field, name, colour in series
)
# entity path -> the fields of its values, in order
FIELDS_OF_ENTITY: dict[str, tuple[str, ...]] = {
    entity: tuple(field for field, _, _ in series) for entity, series in PANELS
}
PLAN_ENTITIES = ("plan/position", "plan/current")


def default_blueprint() -> rrb.Blueprint:
    """The paper's Fig. 4 (a)-(d) on the left, Fig. 5 and 6 and the controller on the right."""

    def series(
        origin: str, name: str, legend: rrb.Corner2D = rrb.Corner2D.RightTop, **kwargs: object
    ) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=origin, name=name, plot_legend=rrb.PlotLegend(corner=legend), **kwargs)

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                series("/motion_time", "(a) motion time T (s)"),
                series("/position", "(b) position (m)", rrb.Corner2D.RightBottom),
                series("/current", "(c) current (A)", rrb.Corner2D.RightBottom),
                series("/error", "(d) output error (m)"),
            ),
            rrb.Vertical(
                series("/disturbance", "Fig. 5 disturbance (A)"),
                series(
                    "/disturbance",
                    "Fig. 6 disturbance, last 1.5 s before the cursor (A)",
                    time_ranges=rrb.VisibleTimeRange(
                        TIMELINE,
                        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-1.5),
                        end=rrb.TimeRangeBoundary.cursor_relative(),
                    ),
                ),
                rrb.Tabs(
                    series("/horizon", "horizon N and K*"),
                    rrb.BarChartView(origin="/plan/position", name="plan: position (m) vs time ahead (s)"),
                    rrb.BarChartView(origin="/plan/current", name="plan: current (A) vs time ahead (s)"),
                    series("/solver", "controller time, QPs"),
                    series("/velocity", "velocity (m/s)"),
                    rrb.TextDocumentView(origin="/run/summary", name="run summary"),
                ),
            ),
            column_shares=[1.0, 1.0],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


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
# is sent anyway; flushing costs about a millisecond, so it is done every few seconds only.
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
        pa.array(rows.reshape(-1).astype(np.float32)),  # a copy, as in _one_per_row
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


class RerunRecorder:
    """Writes the run to a Rerun .rrd file on its own recording stream (never the global one)."""

    def __init__(self, path: Path, info: RunInfo, *, flush_period_s: float = RRD_FLUSH_PERIOD_S) -> None:
        self.path = Path(path)
        self.info = info
        self._buffer = SampleBuffer(info, flush_period_s)
        self._last_status: str | None = None
        self._samples = 0
        self._batches = 0
        self._closed = False
        self._recording_id = str(uuid.uuid4())
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=self._recording_id, send_properties=True)
        with _quiet_stderr():  # the SDK warns that a file without footer is slower to seek; close() writes one
            self._rec.save(self.path, default_blueprint=default_blueprint(), write_footer=False)
        self._write_header()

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
        for entity, colour, n in (("plan/position", _BLUE, info.n_max + 1), ("plan/current", _GREEN, info.n_max)):
            # Static abscissa, colour and width only: static values would hide the plans of every step.
            # (The SDK's BarChart wants values, so they are built and left out.)
            chart = rr.BarChart(np.zeros(n), abscissa=np.arange(n) * info.dt, color=colour, widths=[0.8 * info.dt])
            batches = [
                b for b in chart.as_component_batches() if b.component_descriptor().component != "BarChart:values"
            ]
            rec.log(entity, batches, static=True)
        rec.flush()

    def sample(self, t: float, s: Signals) -> None:
        if self._closed:
            raise RecorderError(f"RerunRecorder({self.path}): sample after close")
        if self._buffer.append(t, s):
            self._write(self._buffer.take())

    def _write(self, batch: Batch | None) -> None:
        if batch is None:
            return
        self._samples += len(batch)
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
            self._rec.flush()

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

    def close(self, summary: dict | None = None, error: str | None = None) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._write(self._buffer.take())
            document = {"summary": json_safe(summary), "error": error, "samples": self._samples}
            self._rec.log(
                "run/summary", rr.TextDocument(json.dumps(document, indent=2), media_type="text/plain"), static=True
            )
            if error is not None:
                last = self._buffer.last_t if self._samples else 0.0
                self._rec.set_time(TIMELINE, duration=np.timedelta64(int(round(last * 1e9)), "ns"))
                self._rec.log("run/events", rr.TextLog(f"run failed: {error}", level=rr.TextLogLevel.ERROR))
        finally:
            self._rec.flush()
            self._rec.disconnect()
        _write_indexed(self.path, self._recording_id)


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Standard error (file descriptor 2) to /dev/null for the duration: the Rerun SDK warns from
    Rust, which no Python filter reaches, and only RUST_LOG set before it is imported would. What
    other threads write to stderr meanwhile (the call to save() takes about a millisecond) is lost."""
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


# The SDK's compaction limits for the viewer (rerun.chunk.OptimizationProfile.LIVE): merged chunks
# of an entity stay below both.
_MERGE_MAX_ROWS = 4096
_MERGE_MAX_BYTES = 384 * 1024
# Chunks sent between two flushes of the rewriting stream: bounds what waits in its queue.
_MERGE_FLUSH_EVERY = 256


class _ChunkMerger:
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
            self._rec.flush()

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


def _write_indexed(path: Path, recording_id: str) -> None:
    """Write the footer-less recording `path` again, with the RRD footer and merged chunks
    (`_ChunkMerger`), and the default blueprint; the new file replaces `path` once complete, so a
    failure leaves the readable file without footer."""
    partial = path.with_name(f".{path.name}.indexing")
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id, send_properties=False)
    try:
        rec.save(partial, default_blueprint=default_blueprint())
        merger = _ChunkMerger(rec)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="RRD file has no footer")
            for chunk in RrdReader(path).stream():
                merger.add(chunk)
        merger.finish()
        rec.flush()
        rec.disconnect()
        os.replace(partial, path)
    except BaseException:
        rec.disconnect()
        partial.unlink(missing_ok=True)
        raise
