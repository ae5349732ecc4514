"""A disk that fills up mid-run (`--out` on a 2 MB tmpfs; mounting needs root, as in CI): one line
naming the failed write, no traceback, the summary .json or a statement that it could not be
written, both logs readable up to the last complete sample by the project's readers and by rerun's
own (`rrd verify` without the footer check, `mcap check --recover`), and after `cosim repair` on a
disk with room, the strict checks too, every sample kept."""

from __future__ import annotations

import json
import shutil

import pytest
from faults import LONG, Cosim, checkers_pass, logs, mounted_tmpfs, one_error_line, read_both
from recorder_files import rerun_accepts


@pytest.fixture
def small_disk(tmp_path):
    yield from mounted_tmpfs(tmp_path / "disk", "2m")


def test_a_disk_that_fills_up_mid_run(tmp_path, small_disk):
    cosim = Cosim(tmp_path)
    stem = small_disk / "run"
    result = cosim.run("run", *LONG, "--out", str(stem))
    assert result.returncode == 1, result.stderr
    error = one_error_line(result.stderr, stem)
    assert error.startswith("writing the logs failed at t = ") and "No space left on device" in error, error
    summary_file = logs(stem)[2]
    if summary_file.is_file():  # where space allowed
        assert json.loads(summary_file.read_text())["status"] == "failed"
    else:
        assert f"the summary {summary_file} could not be written: [Errno 28] No space left on device" in error
    rrd, mcap = read_both(stem)
    assert rrd["t"].size > 100 and mcap["t"].size > 100
    rerun_accepts("rrd", "verify", "--check-footers", "false", str(logs(stem)[0]))
    rerun_accepts("mcap", "check", "--recover", str(logs(stem)[1]))
    assert cosim.tmp_left() == []

    roomy = tmp_path / "roomy"
    roomy.mkdir()
    for path in logs(stem)[:2]:
        shutil.copy(path, roomy / path.name)
    moved = roomy / stem.name
    repaired = cosim.run("repair", str(logs(moved)[0]), str(logs(moved)[1]))
    assert repaired.returncode == 0, repaired.stderr
    checkers_pass(moved)
    after_rrd, after_mcap = read_both(moved)
    assert after_rrd["t"].size == rrd["t"].size and after_mcap["t"].size == mcap["t"].size
    assert cosim.tmp_left() == []
