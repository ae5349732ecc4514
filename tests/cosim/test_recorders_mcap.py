"""The MCAP recorder on real files: rerun's check, the mcap reader, the summary index, memory, cut files, JSON."""

from __future__ import annotations

import json
import tracemalloc

import numpy as np
from mcap.reader import make_reader
from mcap.records import Chunk as McapChunk
from mcap.records import Message
from mcap.stream_reader import StreamReader
from recorder_files import FAIL_ON_RERUN_WARNINGS, N, written

from cosim.recorders import McapRecorder, mcap_chunks, mcapfile, read_mcap, read_mcap_summary
from cosim.recorders.json_numbers import format_fixed

pytestmark = FAIL_ON_RERUN_WARNINGS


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
        for index, chunk in zip(summary.chunk_indexes, chunks, strict=True):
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
    mine = [tracemalloc.Filter(True, module.__file__) for module in (mcapfile, mcap_chunks)]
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
