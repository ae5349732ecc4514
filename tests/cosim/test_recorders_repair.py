"""Logs cut off at any byte (a writer that died mid-record) are read up to their last complete
record by the project's readers, and `cosim.recorders.repair` makes them pass the strict checks
again keeping exactly those samples. The files are real recordings of the synthetic run, cut."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from mcap.reader import make_reader
from recorder_files import N, rerun_accepts

from cosim.recorders import LogReadError, read_mcap, read_mcap_summary, read_rrd, read_rrd_summary
from cosim.recorders.repair import repair, rrd_complete_prefix


@pytest.fixture(scope="module")
def complete(tmp_path_factory, synthetic):
    stem = tmp_path_factory.mktemp("complete") / "run"
    rrd, mcap = synthetic.record(stem, synthetic.run(N), synthetic.info(), summary={"energy": 1.0})
    return rrd, mcap


def _cut(path, tmp_path, fraction):
    cut = tmp_path / path.name
    shutil.copy(path, cut)
    size = int(path.stat().st_size * fraction)
    with open(cut, "r+b") as stream:
        stream.truncate(size)
    return cut


@pytest.mark.parametrize("fraction", [0.35, 0.6, 0.93, 0.999])
def test_an_rrd_cut_anywhere_is_read_and_repaired(complete, tmp_path, fraction):
    cut = _cut(complete[0], tmp_path, fraction)
    end, whole = rrd_complete_prefix(cut)
    assert not whole and end <= cut.stat().st_size
    before = read_rrd(cut)  # the complete frames, although the file ends mid-frame
    assert 0 < before["t"].size <= N
    np.testing.assert_array_equal(before["t"], read_rrd(complete[0])["t"][: before["t"].size])
    repaired = repair(cut)
    assert repaired.changed and repaired.kept_bytes == end
    rerun_accepts("rrd", "verify", str(cut))
    after = read_rrd(cut)
    np.testing.assert_array_equal(after["position_true"], before["position_true"])
    assert read_rrd_summary(cut)["samples"] == before["t"].size
    assert not repair(cut).changed  # complete now: left as it is


@pytest.mark.parametrize("fraction", [0.35, 0.6, 0.93, 0.999])
def test_an_mcap_cut_anywhere_is_read_and_repaired(complete, tmp_path, fraction):
    cut = _cut(complete[1], tmp_path, fraction)
    before = read_mcap(cut)
    assert 0 < before["t"].size <= N
    assert repair(cut).changed
    rerun_accepts("mcap", "check", str(cut))
    with open(cut, "rb") as stream:
        assert make_reader(stream).get_summary() is not None
    after = read_mcap(cut)
    np.testing.assert_array_equal(after["position_true"], before["position_true"])
    stored = read_mcap_summary(cut)
    if before["t"].size < N:  # cut before the run's own summary: one saying so is added
        assert stored["error"].startswith("the log was cut off after t = ")
        assert stored["samples"] == before["t"].size
    else:
        assert stored["summary"] == {"energy": 1.0}


def test_complete_logs_are_left_as_they_are(complete, tmp_path):
    for path in complete:
        copy = tmp_path / path.name
        shutil.copy(path, copy)
        assert not repair(copy).changed
        assert copy.read_bytes() == path.read_bytes()


def test_what_is_not_a_log_is_refused(tmp_path):
    for name, text in (("a.rrd", b"RRF"), ("b.mcap", b"hello"), ("c.txt", b"")):
        (tmp_path / name).write_bytes(text)
    with pytest.raises(LogReadError, match="not a Rerun recording"):
        repair(tmp_path / "a.rrd")
    with pytest.raises(LogReadError, match="not an MCAP file"):
        repair(tmp_path / "b.mcap")
    with pytest.raises(LogReadError, match="expected a .rrd or .mcap log"):
        repair(tmp_path / "c.txt")
