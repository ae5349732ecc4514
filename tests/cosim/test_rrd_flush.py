"""A Rerun file sink that stops taking data cannot hold a run up (the real SDK, real files, no mocks).

rerun-sdk 0.41 waits without a bound in save(), flush() (without a timeout), disconnect() and its own
handler at exit when its file writer stops: on a full disk (the writer thread ends on the failed
write, and a flush queued behind it is never answered) or on a pipe nobody reads. The recorder bounds
each wait (cosim.recorders.rrd), gives the stream up, and says in one line that the Rerun log may be
incomplete; the MCAP log and the summary have every sample. The stalled sink here is a FIFO whose
reader stops reading (the writer blocks once the pipe's 64 KiB are full), and a tmpfs that fills up.
"""

from __future__ import annotations

import json
import os
import re
import select
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import synthetic_info, synthetic_run
from faults import Cosim, logs, mounted_tmpfs, one_error_line, read_both
from recorder_files import rerun_accepts

from cosim.recorders import RecorderError, RerunRecorder, read_mcap, read_rrd, rrd_sink

HERE = Path(__file__).resolve().parent


class StalledPipe:
    """A FIFO at `path` whose reader takes the first `first` bytes, then stops reading but keeps it open:
    a writer blocks once the pipe's buffer is full, as on a share that stops answering."""

    def __init__(self, path: Path, first: int) -> None:
        os.mkfifo(path)
        self.path = path
        self.fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # open before the writer: its open does not block
        self.data = bytearray()
        self._first = first
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read_first, daemon=True)
        self._reader.start()

    def _read_first(self) -> None:
        while len(self.data) < self._first and not self._stop.is_set():
            chunk = self._read(self._first - len(self.data))
            if chunk is not None:
                self.data.extend(chunk)

    def _read(self, n: int) -> bytes | None:
        """Up to `n` bytes, b"" once no writer has it open (or none yet), None if none came in 50 ms."""
        readable, _, _ = select.select([self.fd], [], [], 0.05)
        if not readable:
            return None
        try:
            chunk = os.read(self.fd, n)
        except BlockingIOError:
            return None
        if not chunk:
            time.sleep(0.01)  # no writer: select() returns at once
        return chunk

    def drain(self, timeout: float) -> bool:
        """Read on until every writer has closed the pipe: whether that came within `timeout` s."""
        self._stop.set()
        self._reader.join()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            chunk = self._read(1 << 20)
            if chunk == b"":
                return True
            if chunk:
                self.data.extend(chunk)
        return False

    def saved(self, path: Path) -> Path:
        """What the reader got, as a file."""
        path.write_bytes(bytes(self.data))
        return path

    def close(self) -> None:
        self._stop.set()
        os.close(self.fd)


@pytest.fixture
def pipes():
    made: list[StalledPipe] = []

    def make(path: Path, first: int) -> StalledPipe:
        made.append(StalledPipe(path, first))
        return made[-1]

    yield make
    for pipe in made:
        pipe.close()


def test_a_rerun_log_whose_reader_stops_mid_run(tmp_path, pipes):
    """The periodic flush at t = 9.99 s waits its 5 s and gives the stream up; the run goes on to its
    end (15 s simulated), the MCAP log has every sample, the summary is written, one line says the
    Rerun log may be incomplete, and what reached the pipe reads back up to where it stopped."""
    cosim = Cosim(tmp_path)
    stem = tmp_path / "run"
    rrd, mcap, summary_file = logs(stem)
    pipe = pipes(rrd, first=300_000)  # about 3 s of the run
    start = time.monotonic()
    result = cosim.run("run", "--out", str(stem), "--set", "duration=15", timeout=120)
    wall = time.monotonic() - start
    assert result.returncode == 1, result.stderr
    error = one_error_line(result.stderr, stem)
    assert re.fullmatch(
        "the logs could not be finalised: RerunRecorder: the Rerun log "
        + re.escape(str(rrd))
        + r" may be incomplete: its flush at t = 9\.99 s failed after 5\.\d s: Flush timed out.*",
        error,
    ), error
    # it waited the flush's timeout, and not much more: the run alone takes 2-3 s here
    assert rrd_sink.FLUSH_TIMEOUT_S <= wall < rrd_sink.FLUSH_TIMEOUT_S + rrd_sink.GIVEN_UP_WAIT_S + 15, wall
    summary = json.loads(summary_file.read_text())
    assert summary["status"] == "ok" and summary["steps"] == 1500, summary
    written = read_mcap(mcap)
    assert written["t"].size == 1500
    rerun_accepts("mcap", "check", str(mcap))
    assert pipe.drain(timeout=10)  # the process is gone: the rest of the pipe, then its end
    got = read_rrd(pipe.saved(tmp_path / "got.rrd"))
    n = got["t"].size
    assert 100 < n < 1000, n  # a prefix: up to where the reader stopped (about 3 s)
    for field in ("t", "position_true", "current"):
        np.testing.assert_array_equal(got[field], written[field][:n])
    assert cosim.tmp_left() == []


_OPEN_AND_EXIT = """
import sys, time
sys.path.insert(0, sys.argv[2])
from conftest import synthetic_info, synthetic_run
from cosim.recorders import RecorderError, RerunRecorder

start = time.monotonic()
recorder = RerunRecorder(sys.argv[1], synthetic_info(), flush_timeout_s=0.5, close_timeout_s=0.5)
opened = time.monotonic() - start
for s in synthetic_run(300):
    recorder.sample(s.t, s)
try:
    recorder.close(summary={})
except RecorderError as exc:
    print(exc)
print(f"{opened:.3f} {time.monotonic() - start:.3f} {time.time():.3f}", flush=True)
"""


def test_a_rerun_log_nobody_reads_opens_closes_and_exits_within_bounds(tmp_path, pipes):
    """A pipe that takes nothing: save() (which waits for the new sink without a bound) gives up after
    the flush timeout, close() after a short wait, and the process exits although the SDK's handler at
    exit would wait for the stuck stream forever (it is bounded once a stream is given up)."""
    rrd = tmp_path / "run.rrd"
    pipe = pipes(rrd, first=0)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE.parents[1]), os.environ.get("PYTHONPATH", "")]))
    result = subprocess.run(
        [sys.executable, "-c", _OPEN_AND_EXIT, str(rrd), str(HERE)], capture_output=True, text=True, timeout=60, env=env
    )
    ended = time.time()
    assert result.returncode == 0, result.stderr
    message, times = result.stdout.strip().splitlines()
    assert message == f"the Rerun log {rrd} may be incomplete: opening it did not end within 0.5 s"
    opened, closed, at = (float(x) for x in times.split())
    assert 0.5 <= opened < 0.5 + 1.0, opened
    assert closed - opened < rrd_sink.GIVEN_UP_WAIT_S + 1.0, (opened, closed)
    assert ended - at < rrd_sink.EXIT_TIMEOUT_S + 1.5, ended - at  # the exit, bounded
    assert pipe.drain(timeout=10)


def test_a_rerun_log_whose_reader_stops_before_the_close(tmp_path, pipes):
    """The last flush (3 s of samples, no periodic flush yet) waits its timeout; close() raises in one
    line and does not wait for the end of the file. Read again, the pipe gets the rest: the stream
    given up then ends by itself, with every sample and the summary."""
    rrd = tmp_path / "run.rrd"
    pipe = pipes(rrd, first=100_000)  # the header (84 KB) and a batch or two (63 KB each), not all 3
    samples = synthetic_run(300)
    recorder = RerunRecorder(rrd, synthetic_info(), flush_timeout_s=0.5, close_timeout_s=0.5)
    for s in samples:
        recorder.sample(s.t, s)
    raised: list[Exception] = []
    start = time.monotonic()
    closer = threading.Thread(target=lambda: _close(recorder, raised), daemon=True)
    closer.start()
    closer.join(10)  # a close that blocks fails the test instead of hanging it
    took = time.monotonic() - start
    assert not closer.is_alive()
    assert 0.5 <= took < 0.5 + 1.0, took
    assert [str(e) for e in raised] == [
        f"the Rerun log {rrd} may be incomplete: its last flush at t = 2.99 s did not end within 0.5 s"
    ]
    assert pipe.drain(timeout=30)
    got = read_rrd(pipe.saved(tmp_path / "got.rrd"))
    np.testing.assert_allclose(got["t"], [s.t for s in samples], rtol=0, atol=1e-9)  # the ns of the log
    np.testing.assert_array_equal(got["position_true"], [s.position_true for s in samples])


def _close(recorder: RerunRecorder, raised: list[Exception]) -> None:
    try:
        recorder.close(summary={"energy": 1.0})
    except RecorderError as exc:
        raised.append(exc)


@pytest.fixture
def tiny_disk(tmp_path):
    """184 KB: the .rrd of a default run (203 KB before its footer) does not fit."""
    yield from mounted_tmpfs(tmp_path / "tiny", "184k")


@pytest.fixture
def small_disk(tmp_path):
    """500 KB: a default run's logs fit (.rrd 203 KB, .mcap 101 KB), not its .rrd written again (266 KB)."""
    yield from mounted_tmpfs(tmp_path / "small", "500k")


def test_a_rerun_log_on_a_disk_that_fills_up(tmp_path, tiny_disk):
    """The .rrd (a link) on a disk that fills up before the end of the run, the MCAP log and the summary
    on one with room. The SDK's writer thread ends on the failed write; the last flush then fails at
    once, or, when it was queued behind that write, is never answered (the hang seen before, about 1
    run in 7 here): either way the run ends in one line, within the close timeout."""
    cosim = Cosim(tmp_path)
    stem = tmp_path / "run"
    rrd, mcap, summary_file = logs(stem)
    rrd.symlink_to(tiny_disk / rrd.name)
    start = time.monotonic()
    result = cosim.run("run", "--out", str(stem), timeout=120)
    wall = time.monotonic() - start
    assert result.returncode == 1, result.stderr
    error = one_error_line(result.stderr, stem)
    assert re.fullmatch(
        "the logs could not be finalised: RerunRecorder: the Rerun log "
        + re.escape(str(rrd))
        + r" may be incomplete: its last flush at t = 2\.49 s "
        + r"(failed: File-writer thread shut down prematurely|did not end within 10 s)",
        error,
    ), error
    assert wall < rrd_sink.CLOSE_TIMEOUT_S + 15, wall
    summary = json.loads(summary_file.read_text())
    assert summary["status"] == "ok" and summary["steps"] == 250, summary
    got, written = read_both(stem)  # the same samples where both have them
    assert written["t"].size == 250 and 100 < got["t"].size < 250, got["t"].size
    rerun_accepts("rrd", "verify", "--check-footers", "false", str(rrd))
    rerun_accepts("mcap", "check", str(mcap))
    assert cosim.tmp_left() == []


def test_a_disk_with_room_for_the_run_but_not_for_its_rrd_written_again(tmp_path, small_disk):
    """close() writes the .rrd again with its footer (rrd_rewrite); on a disk that fills up meanwhile
    the SDK's writer stops and only logs it. The new file is found cut off and dropped: the run says
    so in one line and keeps the file it wrote, every sample readable (before, it replaced that file
    by the cut one and exited 0)."""
    cosim = Cosim(tmp_path)
    stem = small_disk / "run"
    rrd, mcap, summary_file = logs(stem)
    result = cosim.run("run", "--out", str(stem), timeout=120)
    assert result.returncode == 1, result.stderr
    error = one_error_line(result.stderr, stem)
    assert error == (
        f"the logs could not be finalised: RerunRecorder: writing {rrd} again with its footer failed "
        "(the new file was cut off: its writer stopped); it is left as it was"
    )
    summary = json.loads(summary_file.read_text())
    assert summary["status"] == "ok" and summary["steps"] == 250, summary
    got, written = read_both(stem)
    assert got["t"].size == written["t"].size == 250
    rerun_accepts("rrd", "verify", "--check-footers", "false", str(rrd))
    assert sorted(p.name for p in small_disk.iterdir()) == sorted([rrd.name, mcap.name, summary_file.name])
    assert cosim.tmp_left() == []


def test_on_a_working_disk_every_flush_ends_and_the_file_is_whole(tmp_path, monkeypatch):
    """The header's and each periodic flush (10 batches) end without giving the stream up, and the
    file written again on close verifies. Their speed (0.3-0.8 ms a flush, against the 5 s timeout;
    the close about 20 ms) is measured by benchmarks/bench_recorders.py, not here."""
    flushes: list[float] = []
    flush = RerunRecorder._flush

    def counted(self: RerunRecorder, t: float) -> None:
        flush(self, t)
        flushes.append(t)

    monkeypatch.setattr(RerunRecorder, "_flush", counted)
    rrd = tmp_path / "run.rrd"
    recorder = RerunRecorder(rrd, synthetic_info())
    for s in synthetic_run(2000):  # 20 batches: two periodic flushes
        recorder.sample(s.t, s)
    assert recorder._given_up is None
    recorder.close(summary={})
    assert len(flushes) == 3, flushes
    rerun_accepts("rrd", "verify", str(rrd))  # whole, with its footer
