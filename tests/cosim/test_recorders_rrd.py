"""The Rerun recorder on real files: rerun's verify, the blueprint, the chunks merged on close, memory."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from recorder_files import FAIL_ON_RERUN_WARNINGS, N, rerun_accepts, written
from rerun.chunk import RrdReader

from cosim.recorders import RerunRecorder, read_rrd, read_rrd_summary, rrd_rewrite
from cosim.recorders.rrd_layout import PANELS, PLAN_ENTITIES
from cosim.signals import SCALAR_FIELDS

pytestmark = FAIL_ON_RERUN_WARNINGS


def test_rrd_chunks_of_an_entity_are_merged_on_close_within_the_limit(tmp_path, synthetic, monkeypatch):
    monkeypatch.setattr(rrd_rewrite, "_MERGE_MAX_ROWS", 250)  # three 1 s chunks of 100 rows: 200 + 100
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
    rerun_accepts("rrd", "verify", str(path))  # with its footer


def test_rrd_left_without_footer_if_writing_it_again_fails(tmp_path, synthetic, monkeypatch):
    def fail(self, chunk):
        raise OSError("disk full")

    monkeypatch.setattr(rrd_rewrite.ChunkMerger, "add", fail)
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


def test_two_rerun_recorders_in_one_process_keep_to_their_own_files(tmp_path, synthetic):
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
