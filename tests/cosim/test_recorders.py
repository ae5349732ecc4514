"""The Rerun and MCAP recorders, on real files: round trip, validity, errors, a killed writer."""

from __future__ import annotations

import json
import pickle
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk as McapChunk
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rerun.chunk import RrdReader

from cosim import viewer
from cosim.recorders import (
    McapRecorder,
    Recorder,
    RecorderError,
    RerunRecorder,
    mcapfile,
    open_recorders,
    read_mcap,
    read_mcap_run_info,
    read_mcap_summary,
    read_rrd,
    read_rrd_summary,
    rrd,
)
from cosim.recorders.mcapfile import format_fixed
from cosim.recorders.rrd import PANELS, PLAN_ENTITIES
from cosim.signals import SCALAR_FIELDS

N = 300  # 3 s at 100 Hz: six MCAP batches of 0.5 s, three Rerun batches of 1 s

# A warning of the Rerun SDK means data it did not log (its converters warn instead of raising).
pytestmark = pytest.mark.filterwarnings("error::rerun.error_utils.RerunWarning")


def written(samples, field: str) -> np.ndarray:
    return np.array([getattr(s, field) for s in samples], dtype=np.float64)


def rerun_cli(*args: str) -> subprocess.CompletedProcess:
    """Run the rerun command line of the installed rerun-sdk, analytics off."""
    try:
        command = viewer.rerun_command()
    except viewer.ViewerError as exc:
        pytest.skip(str(exc))
    return subprocess.run([*command, *args], capture_output=True, text=True, timeout=120, env=viewer.rerun_env())


@pytest.fixture(scope="module")
def run_files(tmp_path_factory, synthetic):
    samples = synthetic.run(N)
    stem = tmp_path_factory.mktemp("logs") / "sub" / "paper-offset-free-eompc"
    summary = {
        "energy": 122.52,
        "rms_error_m": 1e-6,
        "per_move": [{"settling_time_s": 0.15}],
        "nan_figure": float("nan"),
    }
    rrd, mcap = synthetic.record(stem, samples, synthetic.info(), summary=summary)
    return samples, rrd, mcap, summary


def test_both_logs_hold_exactly_what_was_written(run_files):
    samples, rrd, mcap, _ = run_files
    from_rrd, from_mcap = read_rrd(rrd), read_mcap(mcap)
    assert list(from_rrd) == list(SCALAR_FIELDS) == list(from_mcap)
    for name in SCALAR_FIELDS:
        assert from_rrd[name].dtype == np.float64 and from_rrd[name].shape == (N,), name
        np.testing.assert_array_equal(from_rrd[name], from_mcap[name], err_msg=name)  # NaN == NaN here
        if name == "t":  # both logs keep time in integer nanoseconds
            np.testing.assert_allclose(from_rrd["t"], written(samples, "t"), rtol=0, atol=1e-9)
            assert np.all(np.diff(from_rrd["t"]) > 0)
        else:
            np.testing.assert_array_equal(from_rrd[name], written(samples, name), err_msg=name)
    assert np.isnan(from_rrd["velocity"]).all() and np.isnan(from_mcap["disturbance_estimate"][:40]).all()


def test_rrd_passes_rerun_rrd_verify_and_stores_the_blueprint(run_files):
    _, rrd, _, _ = run_files
    result = rerun_cli("rrd", "verify", str(rrd))
    assert result.returncode == 0, result.stdout + result.stderr
    reader = RrdReader(rrd)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    chunks = reader.stream().to_chunks()
    entities = {chunk.entity_path for chunk in chunks}
    for entity in ("/position", "/current", "/error", "/disturbance", "/plan/position", "/run/summary"):
        assert entity in entities
    # One entity per panel, its series as the instances of one Scalars row, named statically.
    temporal = [c for c in chunks if not c.is_static and c.entity_path not in ("/solver/status",)]
    assert {c.entity_path for c in temporal} == {"/" + e for e, _ in PANELS} | {"/" + e for e in PLAN_ENTITIES}
    # Written as three 1 s chunks per entity, merged into one on close (see test_rrd_chunks_...).
    assert len(temporal) == len(PANELS) + len(PLAN_ENTITIES)
    for entity, series in PANELS:
        rows = [c.to_record_batch().column("Scalars:scalars") for c in temporal if c.entity_path == "/" + entity]
        assert sum(len(r) for r in rows) == N and all(set(r.value_lengths().to_pylist()) == {len(series)} for r in rows)
        styles = [c.to_record_batch() for c in chunks if c.is_static and c.entity_path == "/" + entity]
        assert [n for b in styles for n in b.column("SeriesLines:names").flatten().to_pylist()] == [
            n for _, n, _ in series
        ]
    # The plans: one bar chart per step over the time ahead; the static part must hold no values
    # (static data hides the temporal data of the same component).
    plan_chunks = [c for c in reader.stream().to_chunks() if c.entity_path == "/plan/position"]
    static = [c.to_record_batch().schema.names for c in plan_chunks if c.is_static]
    assert static and all("BarChart:abscissa" in names and "BarChart:values" not in names for names in static)
    assert sum(c.num_rows for c in plan_chunks if not c.is_static) == N


def test_read_rrd_reads_the_earlier_layout_of_one_entity_per_series(tmp_path, synthetic):
    import rerun as rr

    from cosim.recorders.readers import _RRD_ONE_SERIES_ENTITIES

    samples = synthetic.run(150)
    rec = rr.RecordingStream("cosim", recording_id="earlier-layout")
    rec.save(tmp_path / "earlier.rrd")
    for entity, (field,) in [*_RRD_ONE_SERIES_ENTITIES.items(), ("/velocity", ("velocity",))]:
        for part in (samples[:100], samples[100:]):  # two batches
            t = np.array([round(s.t * 1e9) for s in part], dtype="timedelta64[ns]")
            rec.send_columns(
                entity,
                indexes=[rr.TimeColumn("sim_time", duration=t)],
                columns=rr.Scalars.columns(scalars=written(part, field)),
            )
    rec.flush()
    rec.disconnect()
    data = read_rrd(tmp_path / "earlier.rrd")
    for name in SCALAR_FIELDS[1:]:
        np.testing.assert_array_equal(data[name], written(samples, name), err_msg=name)


def test_mcap_passes_rerun_mcap_check_and_the_mcap_reader(run_files):
    _, _, mcap, _ = run_files
    result = rerun_cli("mcap", "check", str(mcap))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "/position" in result.stdout and "/plan" in result.stdout
    with open(mcap, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {channel.topic: cid for cid, channel in summary.channels.items()}
        assert set(topics) == {
            "/position",
            "/current",
            "/disturbance",
            "/horizon",
            "/solver",
            "/plan",
            "/run_info",
            "/summary",
        }
        counts = summary.statistics.channel_message_counts
        assert all(
            counts[topics[t]] == N for t in ("/position", "/current", "/disturbance", "/horizon", "/solver", "/plan")
        )
        assert counts[topics["/summary"]] == 1 and counts[topics["/run_info"]] == 1
        # Indexed reading (what Foxglove does) gives the messages in time order.
        times = [m.log_time for _, _, m in reader.iter_messages(topics=["/position"])]
        assert times == sorted(times) and len(times) == N


def test_rrd_chunks_of_an_entity_are_merged_on_close_within_the_limit(tmp_path, synthetic, monkeypatch):
    monkeypatch.setattr(rrd, "_MERGE_MAX_ROWS", 250)  # three 1 s chunks of 100 rows: 200 + 100
    samples = synthetic.run(N)
    (path,) = synthetic.record(tmp_path / "run", samples, synthetic.info(), kinds=("rrd",))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd"]  # no partial file left
    rows: dict[str, list[int]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        if not chunk.is_static and chunk.entity_path != "/solver/status":
            rows.setdefault(chunk.entity_path, []).append(chunk.num_rows)
    assert rows == {"/" + e: [200, 100] for e in [*(e for e, _ in PANELS), *PLAN_ENTITIES]}
    data = read_rrd(path)
    for name in SCALAR_FIELDS[1:]:
        np.testing.assert_array_equal(data[name], written(samples, name), err_msg=name)
    result = rerun_cli("rrd", "verify", str(path))  # with its footer
    assert result.returncode == 0, result.stdout + result.stderr


def test_rrd_left_without_footer_if_writing_it_again_fails(tmp_path, synthetic, monkeypatch):
    def fail(self, chunk):
        raise OSError("disk full")

    monkeypatch.setattr(rrd._ChunkMerger, "add", fail)
    samples = synthetic.run(150)
    recorder = RerunRecorder(tmp_path / "run.rrd", synthetic.info())
    for s in samples:
        recorder.sample(s.t, s)
    with pytest.raises(OSError, match="disk full"):
        recorder.close(summary={"energy": 1.0})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd"]
    np.testing.assert_array_equal(read_rrd(tmp_path / "run.rrd")["current"], written(samples, "current"))
    assert read_rrd_summary(tmp_path / "run.rrd")["summary"] == {"energy": 1.0}


_RSS_WRITER = """
import pickle, sys
from pathlib import Path
from cosim.recorders import RerunRecorder
samples, info = pickle.loads(Path(sys.argv[1]).read_bytes())
recorder = RerunRecorder(Path(sys.argv[2]), info)
page = 4096
for k in range(int(sys.argv[3])):
    s = samples[k % len(samples)]
    recorder.sample(k * info.dt, s)
    if k % 1000 == 0:
        with open("/proc/self/statm") as f:
            print(k * info.dt, int(f.read().split()[1]) * page / 2**20, flush=True)
recorder.close()
"""


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="reads the resident set size from /proc")
def test_rerun_recorder_memory_stays_flat_while_writing(tmp_path, synthetic):
    # 900 s simulated: 9000 chunks. A file sink that writes the footer keeps about 0.8 kB a chunk
    # (7 MiB here); written without footer during the run, the process stays flat.
    (tmp_path / "samples.pickle").write_bytes(pickle.dumps((synthetic.run(600), synthetic.info())))
    result = subprocess.run(
        [sys.executable, "-c", _RSS_WRITER, str(tmp_path / "samples.pickle"), str(tmp_path / "long.rrd"), "90000"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""  # the SDK's warning of a file without footer is not shown
    t, mib = np.array([line.split() for line in result.stdout.splitlines()], dtype=float).T
    after = t >= 200
    growth = mib[after][-1] - mib[after][0]
    assert growth < 1.5, f"RSS grew {growth:.1f} MiB from t = 200 s to {t[-1]:.0f} s"
    assert len(read_rrd(tmp_path / "long.rrd")["t"]) == 90000


def test_mcap_summary_indexes_every_chunk_of_the_file(tmp_path, synthetic):
    samples = synthetic.run(N)
    recorder = McapRecorder(tmp_path / "run.mcap", synthetic.info(), flush_period_s=0.1)  # 30 chunks of samples
    for s in samples:
        recorder.sample(s.t, s)
    recorder.close(summary={"energy": 1.0})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]  # the spool of the index is gone
    with open(tmp_path / "run.mcap", "rb") as stream:
        chunks = [
            r for r in StreamReader(stream, emit_chunks=True, validate_crcs=True).records if isinstance(r, McapChunk)
        ]
    with open(tmp_path / "run.mcap", "rb") as stream:
        streamed = [r for r in StreamReader(stream, validate_crcs=True).records if isinstance(r, Message)]
    assert len(chunks) == 32 and len(streamed) == 6 * N + 2  # with /run_info and /summary
    data = (tmp_path / "run.mcap").read_bytes()
    with open(tmp_path / "run.mcap", "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)  # checks the summary's CRC
        summary = reader.get_summary()
        assert summary.statistics.chunk_count == len(summary.chunk_indexes) == len(chunks)
        for index, chunk in zip(summary.chunk_indexes, chunks):
            assert data[index.chunk_start_offset] == 0x06  # a Chunk record starts there
            assert (index.message_start_time, index.message_end_time) == (
                chunk.message_start_time,
                chunk.message_end_time,
            )
            assert all(data[offset] == 0x07 for offset in index.message_index_offsets.values())  # Message Index
        # Indexed reading seeks through the chunk index to every message.
        indexed = [m for _, _, m in reader.iter_messages()]
    key = lambda m: (m.log_time, m.channel_id)  # noqa: E731
    assert sorted(map(key, indexed)) == sorted(map(key, streamed)) and [m.log_time for m in indexed] == sorted(
        m.log_time for m in indexed
    )


def test_mcap_writer_keeps_no_memory_per_chunk(tmp_path, synthetic):
    info = synthetic.info()
    samples = synthetic.run(2200)
    recorder = McapRecorder(tmp_path / "run.mcap", info, flush_period_s=info.dt)  # one chunk per sample
    for s in samples[:200]:
        recorder.sample(s.t, s)
    mine = [tracemalloc.Filter(True, mcapfile.__file__)]
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot().filter_traces(mine)
        for s in samples[200:]:
            recorder.sample(s.t, s)
        after = tracemalloc.take_snapshot().filter_traces(mine)
    finally:
        tracemalloc.stop()
    grown = sum(stat.size_diff for stat in after.compare_to(before, "filename"))
    assert grown < 20_000, f"{grown} bytes kept for 2000 chunks"  # a chunk index in memory was about 700 bytes
    recorder.close()
    assert len(read_mcap(tmp_path / "run.mcap")["t"]) == 2200


def test_an_mcap_file_cut_anywhere_reads_up_to_its_last_complete_chunk(tmp_path, synthetic):
    samples = synthetic.run(N)  # six chunks of 50 samples, after the one of /run_info
    (path,) = synthetic.record(tmp_path / "whole", samples, synthetic.info(), kinds=("mcap",))
    data = path.read_bytes()
    with open(path, "rb") as stream:
        indexes = make_reader(stream).get_summary().chunk_indexes
    sample_chunks = indexes[1:-1]  # without /run_info and /summary
    assert len(sample_chunks) == 6
    cuts = []
    for k, index in enumerate(sample_chunks):
        cuts.append((index.chunk_start_offset + index.chunk_length // 2, 50 * k))  # inside chunk k
        cuts.append((index.chunk_start_offset + index.chunk_length + 5, 50 * (k + 1)))  # inside its message index
    data_end = indexes[-1].chunk_start_offset + indexes[-1].chunk_length + indexes[-1].message_index_length
    cuts.append((data_end, N))  # the summary section and footer lost
    for size, expected in cuts:
        cut = tmp_path / f"cut-{size}.mcap"
        cut.write_bytes(data[:size])
        got = read_mcap(cut)
        assert len(got["t"]) == expected, size
        np.testing.assert_array_equal(got["position_measured"], written(samples[:expected], "position_measured"))
    assert read_mcap_summary(tmp_path / f"cut-{data_end}.mcap")["samples"] == N


def test_mcap_messages_are_strict_json_matching_their_schemas(run_files):
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema validates the channel schemas")
    samples, _, mcap, _ = run_files

    def no_constants(name):
        raise ValueError(f"JSON constant {name} is not strict JSON")

    with open(mcap, "rb") as stream:
        for schema, channel, message in make_reader(stream).iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            body = json.loads(message.data, parse_constant=no_constants)
            jsonschema.validate(body, json.loads(schema.data))
            stamp = body["timestamp"]
            assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == message.log_time == message.publish_time
    with open(mcap, "rb") as stream:
        plans = [json.loads(m.data) for _, _, m in make_reader(stream).iter_messages(topics=["/plan"])]
    for s, plan in zip(samples, plans):
        for key, values in (("position", s.plan_position), ("current", s.plan_current)):
            got = np.array([np.nan if v is None else v for v in plan[key]], dtype=float)
            if len(values) == 0:  # the sample without a plan
                assert np.isnan(got).all()
            else:
                np.testing.assert_allclose(got, values, rtol=0, atol=5e-10)


def test_summary_and_run_info_are_recorded(run_files):
    _, rrd, mcap, summary = run_files
    expected = {"summary": {**summary, "nan_figure": None}, "error": None, "samples": N}
    assert read_mcap_summary(mcap) == expected
    assert read_rrd_summary(rrd) == expected
    info = read_mcap_run_info(mcap)
    assert info["scenario"] == "paper" and info["n_max"] == "80" and "[plant]" in info["scenario_toml"]


def test_format_fixed_writes_json_numbers_to_a_nanounit():
    values = np.array(
        [[0.0, -0.0, 1e-10, -5e-10, 0.2, -0.2, 2.999999999, -999.5, np.nan, np.inf, -np.inf, 123.456789012]]
    )
    text = b"[" + format_fixed(values)[0] + b"]"
    back = np.array([np.nan if v is None else v for v in json.loads(text)])
    finite = np.isfinite(values[0])
    np.testing.assert_allclose(back[finite], values[0][finite], rtol=0, atol=5e-10)
    assert np.isnan(back[~finite]).all()
    big = format_fixed(np.array([[1234.5, -1e6]]))[0]  # beyond the tables: repr
    assert json.loads(b"[" + big + b"]") == [1234.5, -1e6]


def test_close_is_idempotent_and_a_closed_recorder_refuses_samples(tmp_path, synthetic):
    samples = synthetic.run(30)
    for cls, suffix in ((RerunRecorder, ".rrd"), (McapRecorder, ".mcap")):
        recorder = cls(tmp_path / f"run{suffix}", synthetic.info())
        assert isinstance(recorder, Recorder)
        for s in samples:
            recorder.sample(s.t, s)
        recorder.close(summary={"energy": 1.0})
        recorder.close(summary={"energy": 2.0}, error="ignored: already closed")
        with pytest.raises(RecorderError, match="after close"):
            recorder.sample(1.0, samples[0])
    assert read_mcap_summary(tmp_path / "run.mcap")["summary"] == {"energy": 1.0}
    assert read_rrd_summary(tmp_path / "run.rrd")["summary"] == {"energy": 1.0}
    assert len(read_rrd(tmp_path / "run.rrd")["t"]) == len(read_mcap(tmp_path / "run.mcap")["t"]) == 30


def test_a_failed_run_still_gives_readable_files_with_the_error(tmp_path, synthetic):
    samples = synthetic.run(137)  # ends in the middle of a batch
    error = "FMU call fmi2DoStep returned fmi2Error at t = 1.36 s"
    rrd, mcap = synthetic.record(tmp_path / "failed", samples, synthetic.info(), error=error)
    assert read_mcap_summary(mcap) == {"summary": None, "error": error, "samples": 137}
    assert read_rrd_summary(rrd) == {"summary": None, "error": error, "samples": 137}
    for data in (read_rrd(rrd), read_mcap(mcap)):
        np.testing.assert_array_equal(data["position_true"], written(samples, "position_true"))
    events = [c for c in RrdReader(rrd).stream().to_chunks() if c.entity_path == "/run/events"]
    assert events and error in str(events[0].to_record_batch().column("TextLog:text"))
    assert rerun_cli("rrd", "verify", str(rrd)).returncode == 0
    assert rerun_cli("mcap", "check", str(mcap)).returncode == 0


def test_sample_times_must_increase(tmp_path, synthetic):
    recorder = McapRecorder(tmp_path / "run.mcap", synthetic.info())
    s = synthetic.run(2)
    recorder.sample(0.0, s[0])
    with pytest.raises(RecorderError, match="expected a time after 0.0 s"):
        recorder.sample(0.0, s[1])
    recorder.close(error="times went backwards")


def test_open_recorders_makes_the_folder_and_checks_the_kinds(tmp_path, synthetic):
    assert open_recorders([], tmp_path / "none" / "x", synthetic.info()) == []
    assert not (tmp_path / "none").exists()
    recorders = open_recorders(["rrd", "mcap"], tmp_path / "a" / "b" / "run", synthetic.info())
    assert [type(r) for r in recorders] == [RerunRecorder, McapRecorder]
    for r in recorders:
        r.close()
    assert (tmp_path / "a" / "b" / "run.rrd").is_file() and (tmp_path / "a" / "b" / "run.mcap").is_file()
    with pytest.raises(RecorderError, match="expected one of \\['mcap', 'rrd'\\] but found 'csv'"):
        open_recorders(["rrd", "csv"], tmp_path / "c" / "run", synthetic.info())


def test_two_rerun_recorders_in_one_process_keep_to_their_own_files(tmp_path, synthetic):
    import rerun as rr

    a = RerunRecorder(tmp_path / "a.rrd", synthetic.info(controller="eompc"))
    b = RerunRecorder(tmp_path / "b.rrd", synthetic.info(controller="offset-free-mpc"))
    samples = synthetic.run(120)
    for s in samples:
        a.sample(s.t, s)
    for s in samples[:70]:
        b.sample(s.t, s)
    a.close()
    b.close()
    assert len(read_rrd(tmp_path / "a.rrd")["t"]) == 120 and len(read_rrd(tmp_path / "b.rrd")["t"]) == 70
    assert rr.get_global_data_recording() is None


_WRITER = """
import pickle, sys, time
from pathlib import Path
from cosim.recorders import open_recorders
samples, info = pickle.loads(Path(sys.argv[1]).read_bytes())
recorders = open_recorders(["rrd", "mcap"], Path(sys.argv[2]), info)
for k, s in enumerate(samples):
    for r in recorders:
        r.sample(s.t, s)
    if (k + 1) % 25 == 0:
        print(k + 1, flush=True)
    time.sleep(0.002)
"""


def test_a_writer_killed_mid_run_leaves_files_readable_up_to_the_last_second(tmp_path, synthetic):
    samples = synthetic.run(2000)
    (tmp_path / "samples.pickle").write_bytes(pickle.dumps((samples, synthetic.info())))
    stem = tmp_path / "killed"
    writer = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(tmp_path / "samples.pickle"), str(stem)], stdout=subprocess.PIPE, text=True
    )
    reported = 0
    deadline = time.monotonic() + 120
    try:
        while reported < 430 and time.monotonic() < deadline:  # 4.3 s simulated: 8 whole batches and a part
            line = writer.stdout.readline()
            if not line:
                break
            reported = int(line)
    finally:
        writer.send_signal(signal.SIGKILL)
        writer.wait(timeout=30)
    assert reported >= 430, f"the writer stopped after {reported} samples"
    assert writer.returncode == -signal.SIGKILL
    for name, data in (("rrd", read_rrd(stem.with_suffix(".rrd"))), ("mcap", read_mcap(stem.with_suffix(".mcap")))):
        n = len(data["t"])  # at most a second lost (the batch in progress), plus the 25 between reports
        assert reported - 125 <= n <= len(samples), f"{name}: {n} samples read after {reported} were written"
        for field in ("position_measured", "current", "disturbance_estimate", "k_star"):
            np.testing.assert_array_equal(data[field], written(samples[:n], field), err_msg=f"{name} {field}")
    assert read_mcap_summary(stem.with_suffix(".mcap")) is None and read_rrd_summary(stem.with_suffix(".rrd")) is None
    # No footer: the structural check still passes when told not to ask for one.
    result = rerun_cli("rrd", "verify", "--check-footers", "false", str(stem.with_suffix(".rrd")))
    assert result.returncode == 0, result.stdout + result.stderr
