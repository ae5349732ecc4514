"""What the recorder tests share: the run they write, and checks on the files."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from cosim import viewer

N = 300  # 3 s at 100 Hz: six MCAP batches of 0.5 s, three Rerun batches of 1 s

# A warning of the Rerun SDK means data it did not log (its converters warn instead of raising).
FAIL_ON_RERUN_WARNINGS = pytest.mark.filterwarnings("error::rerun.error_utils.RerunWarning")


def written(samples, field: str) -> np.ndarray:
    return np.array([getattr(s, field) for s in samples], dtype=np.float64)


def rerun_cli(*args: str) -> subprocess.CompletedProcess:
    """Run the rerun command line of the installed rerun-sdk, analytics off."""
    try:
        command = viewer.rerun_command()
    except viewer.ViewerError as exc:
        pytest.skip(str(exc))
    return subprocess.run([*command, *args], capture_output=True, text=True, timeout=120, env=viewer.rerun_env())


def rerun_accepts(*args: str) -> subprocess.CompletedProcess:
    """Run the rerun command line (`rerun_cli`) and assert that it succeeds."""
    result = rerun_cli(*args)
    assert result.returncode == 0, result.stdout + result.stderr
    return result


def record_run(tmp_path_factory, synthetic):
    """N samples written to both logs with a summary: (samples, rrd path, mcap path, summary)."""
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
