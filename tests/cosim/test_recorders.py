"""Both recorders on real files: one run checked by the readers, rerun and mcap; life cycle, errors, a killed writer."""

from __future__ import annotations

import json
import pickle
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from recorder_files import FAIL_ON_RERUN_WARNINGS, N, record_run, rerun_accepts, written
from rerun.chunk import RrdReader

from cosim.recorders import (
    McapRecorder,
    Recorder,
    RecorderError,
    RerunRecorder,
    open_recorders,
    read_mcap,
    read_mcap_run_info,
    read_mcap_summary,
    read_rrd,
    read_rrd_summary,
)
from cosim.recorders.rrd_layout import PANELS, PLAN_ENTITIES
from cosim.signals import SCALAR_FIELDS

pytestmark = FAIL_ON_RERUN_WARNINGS


@pytest.fixture(scope="module")
def run_files(tmp_path_factory, synthetic):
    return record_run(tmp_path_factory, synthetic)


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
    rerun_accepts("rrd", "verify", str(rrd))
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


def test_rrd_series_of_a_panel_are_one_entity_named_statically(run_files):
    _, rrd, _, _ = run_files
    chunks = RrdReader(rrd).stream().to_chunks()
    temporal = [c for c in chunks if not c.is_static and c.entity_path not in ("/solver/status",)]
    for entity, series in PANELS:
        rows = [c.to_record_batch().column("Scalars:scalars") for c in temporal if c.entity_path == "/" + entity]
        assert sum(len(r) for r in rows) == N and all(set(r.value_lengths().to_pylist()) == {len(series)} for r in rows)
        styles = [c.to_record_batch() for c in chunks if c.is_static and c.entity_path == "/" + entity]
        assert [n for b in styles for n in b.column("SeriesLines:names").flatten().to_pylist()] == [
            n for _, n, _ in series
        ]


def test_rrd_plans_are_bar_charts_whose_static_part_holds_no_values(run_files):
    # One bar chart per step over the time ahead; the static part must hold no values (static data
    # hides the temporal data of the same component).
    _, rrd, _, _ = run_files
    plan_chunks = [c for c in RrdReader(rrd).stream().to_chunks() if c.entity_path == "/plan/position"]
    static = [c.to_record_batch().schema.names for c in plan_chunks if c.is_static]
    assert static and all("BarChart:abscissa" in names and "BarChart:values" not in names for names in static)
    assert sum(c.num_rows for c in plan_chunks if not c.is_static) == N


def test_mcap_passes_rerun_mcap_check_and_the_mcap_reader(run_files):
    _, _, mcap, _ = run_files
    result = rerun_accepts("mcap", "check", str(mcap))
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
    for s, plan in zip(samples, plans, strict=True):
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
    rerun_accepts("rrd", "verify", str(rrd))
    rerun_accepts("mcap", "check", str(mcap))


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
    rerun_accepts("rrd", "verify", "--check-footers", "false", str(stem.with_suffix(".rrd")))
