"""Recorders that write a run to Rerun (.rrd) and MCAP logs, and the readers of those logs."""

from cosim.recorders import quiet_sink  # noqa: F401 - first: before the Rerun SDK is imported
from cosim.recorders.base import FLUSH_PERIOD_S, RRD_FLUSH_PERIOD_S, Recorder, RecorderError
from cosim.recorders.files import RECORDER_KINDS, open_recorders
from cosim.recorders.mcapfile import McapRecorder
from cosim.recorders.readers import (
    LogReadError,
    read_mcap,
    read_mcap_run_info,
    read_mcap_summary,
    read_rrd,
    read_rrd_summary,
)
from cosim.recorders.rrd import RerunRecorder, default_blueprint

__all__ = [
    "FLUSH_PERIOD_S",
    "LogReadError",
    "McapRecorder",
    "RECORDER_KINDS",
    "RRD_FLUSH_PERIOD_S",
    "Recorder",
    "RecorderError",
    "RerunRecorder",
    "default_blueprint",
    "open_recorders",
    "read_mcap",
    "read_mcap_run_info",
    "read_mcap_summary",
    "read_rrd",
    "read_rrd_summary",
]
