"""What the fault-injection tests share: real `cosim` processes with a private TMPDIR, waiting until a
run is mid-way, and the checks made after every fault (one line, exit code, summary, both logs read
back by the project's readers and passing rerun's own checks, nothing left in TMPDIR)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from recorder_files import rerun_accepts, rerun_cli

from cosim.recorders import read_mcap, read_rrd

REPO = Path(__file__).resolve().parents[2]
LONG = ("--set", "duration=600")  # stopped after some seconds of progress, long before its end


def mounted_tmpfs(folder: Path, size: str) -> Iterator[Path]:
    """A tmpfs of `size` (mount's syntax: 2m, 184k) at `folder`, unmounted after; skips the test where
    it cannot be mounted (mounting needs root, as in CI). For a fixture: `yield from`."""
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a {size} tmpfs here (needs root): {mounted.stderr.decode().strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


class Cosim:
    """`python -m cosim` in subprocesses, with a TMPDIR of their own (`tmpdir`)."""

    def __init__(self, tmp_path: Path) -> None:
        self.tmpdir = tmp_path / "tmpdir"
        self.tmpdir.mkdir()
        path = os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH", "")) if p)
        self.env = dict(os.environ, TMPDIR=str(self.tmpdir), COSIM_PROGRESS="0", PYTHONPATH=path)

    def command(self, *args: str) -> list[str]:
        return [sys.executable, "-m", "cosim", *args]

    def start(self, *args: str) -> subprocess.Popen[str]:
        return subprocess.Popen(
            self.command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=self.env
        )

    def run(self, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        return subprocess.run(self.command(*args), capture_output=True, text=True, env=self.env, timeout=timeout)

    def tmp_left(self) -> list[str]:
        return sorted(p.name for p in self.tmpdir.iterdir())


def logs(stem: Path) -> tuple[Path, Path, Path]:
    return stem.with_name(f"{stem.name}.rrd"), stem.with_name(f"{stem.name}.mcap"), stem.with_name(f"{stem.name}.json")


def wait_mid_run(proc: subprocess.Popen[str], stem: Path, min_bytes: int = 300_000, timeout: float = 120) -> None:
    """Until both logs of the running `proc` hold `min_bytes` (several simulated seconds)."""
    rrd, mcap, _ = logs(stem)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        if all(p.is_file() and p.stat().st_size >= min_bytes for p in (rrd, mcap)):
            return
        time.sleep(0.05)
    raise AssertionError(f"{stem}: the logs did not grow to {min_bytes} bytes in {timeout} s")


def one_error_line(err: str, stem: Path | None) -> str:
    """The `Error: ...` line, after checking that stderr holds nothing else (but the kept logs)."""
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert lines and lines[0].startswith("Error: "), err
    rest = lines[1:]
    if stem is not None and rest:
        assert rest == [f"Logs up to the failure: {', '.join(str(p) for p in logs(stem) if p.is_file())}"], err
    else:
        assert rest == [], err
    return lines[0].removeprefix("Error: ")


def failed_summary(stem: Path, error: str) -> dict:
    """The summary .json: status failed, its error the one reported."""
    summary = json.loads(logs(stem)[2].read_text())
    assert summary["status"] == "failed" and summary["error"] == error, summary
    return summary


def read_both(stem: Path) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Both logs by the project's readers: the same samples where both have them."""
    rrd, mcap = read_rrd(logs(stem)[0]), read_mcap(logs(stem)[1])
    n = min(rrd["t"].size, mcap["t"].size)
    assert n > 0
    for field in ("t", "position_true", "current"):
        np.testing.assert_array_equal(rrd[field][:n], mcap[field][:n])
    return rrd, mcap


def checkers_pass(stem: Path) -> None:
    """`rerun rrd verify` (footer included), `rerun mcap check`, and `mcap`'s make_reader with a summary."""
    rrd, mcap, _ = logs(stem)
    rerun_accepts("rrd", "verify", str(rrd))
    rerun_accepts("mcap", "check", str(mcap))
    with open(mcap, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None and summary.statistics.message_count > 0


def checkers_refuse(stem: Path) -> None:
    """The strict checks fail (a log cut off): what `cosim repair` must undo."""
    rrd, mcap, _ = logs(stem)
    assert rerun_cli("rrd", "verify", str(rrd)).returncode != 0
    assert rerun_cli("mcap", "check", str(mcap)).returncode != 0


def stopped_cleanly(cosim: Cosim, proc: subprocess.Popen[str], stem: Path, code: int, error_start: str) -> dict:
    """After a fault the process lived through: every check of the fault-injection tests."""
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == code, err
    error = one_error_line(err, stem)
    assert error.startswith(error_start), err
    summary = failed_summary(stem, error)
    rrd, mcap = read_both(stem)
    assert rrd["t"].size == mcap["t"].size == summary["steps"] > 100  # every sample done is in both logs
    checkers_pass(stem)
    assert cosim.tmp_left() == []
    return summary
