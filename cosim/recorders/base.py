"""The recorder interface, and the sample buffer and life cycle that both recorders share.

A recorder receives one `Signals` per control sample and writes it to a log file. To stay cheap in
the stepping loop it only copies the numbers into preallocated arrays; every `FLUSH_PERIOD_S`
simulated seconds the batch is encoded and written at once and handed to the operating system, so
that a process that dies loses at most the batch in progress.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from cosim.errors import FailureError
from cosim.signals import SCALAR_FIELDS, RunInfo, Signals

# Simulated seconds between two writes of the buffered samples (MCAP; Rerun uses RRD_FLUSH_PERIOD_S).
FLUSH_PERIOD_S = 0.5
# Rerun's cost is mostly per chunk (about 80 us each, one per entity and batch), so it writes 1 s
# batches: about 18 us per sample instead of 35 at 0.5 s; a crash still loses less than a second.
RRD_FLUSH_PERIOD_S = 1.0


class RecorderError(FailureError):
    """A recorder was used wrongly (after close, with an unknown kind, with a bad sample)."""


@runtime_checkable
class Recorder(Protocol):
    """Receives every control sample of one run and writes it to a log."""

    def sample(self, t: float, s: Signals) -> None:
        """Record the sample taken at simulated time `t` (s)."""

    def close(self, summary: dict[str, Any] | None = None, error: str | None = None) -> None:
        """Write what is buffered, the run summary and the error of a failed run; idempotent."""


@dataclass(frozen=True, slots=True)
class Batch:
    """Views on the buffered samples of one batch; valid until the buffer is appended to again."""

    scalars: np.ndarray  # (len(SCALAR_FIELDS), n), rows in SCALAR_FIELDS order, row 0 is t
    time_ns: np.ndarray  # (n,) int64, t rounded to the nanosecond
    plan_position: np.ndarray  # (n, n_max + 1)
    plan_current: np.ndarray  # (n, n_max)
    status: list[str]

    def __len__(self) -> int:
        return int(self.time_ns.shape[0])

    def field(self, name: str) -> np.ndarray:
        """The values of one of `SCALAR_FIELDS` (or the derived `error`, `error_measured`)."""
        if name in _DIFFERENCES:
            reference, position = _DIFFERENCES[name]
            difference: np.ndarray = self.field(reference) - self.field(position)
            return difference
        row: np.ndarray = self.scalars[FIELD_INDEX[name]]
        return row


FIELD_INDEX: dict[str, int] = {name: i for i, name in enumerate(SCALAR_FIELDS)}
# the derived fields: name -> (minuend, subtrahend)
_DIFFERENCES = {"error": ("position_ref", "position_true"), "error_measured": ("position_ref", "position_measured")}
_GET_FIELDS = operator.attrgetter(*SCALAR_FIELDS[1:])


def time_to_ns(t: npt.ArrayLike) -> np.ndarray:
    """Simulated seconds to integer nanoseconds, rounded (not truncated)."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


class SampleBuffer:
    """Preallocated storage for the samples of one batch."""

    def __init__(self, info: RunInfo, period_s: float = FLUSH_PERIOD_S) -> None:
        if not (info.dt > 0 and math.isfinite(info.dt)):
            raise RecorderError(f"RunInfo.dt: expected a positive sample time but found {info.dt!r}")
        if info.n_max < 0:
            raise RecorderError(f"RunInfo.n_max: expected a horizon >= 0 but found {info.n_max!r}")
        self.capacity = max(1, round(period_s / info.dt))
        self._scalars = np.empty((len(SCALAR_FIELDS), self.capacity))
        self._plan_position = np.full((self.capacity, info.n_max + 1), np.nan)
        self._plan_current = np.full((self.capacity, info.n_max), np.nan)
        self._status: list[str] = []
        self.count = 0
        self.last_t = -math.inf

    def append(self, t: float, s: Signals) -> bool:
        """Copy one sample in; True when the buffer is full and must be taken."""
        if not t > self.last_t:  # also rejects NaN
            raise RecorderError(f"sample time: expected a time after {self.last_t!r} s but found {t!r}")
        i = self.count
        self._scalars[0, i] = t
        self._scalars[1:, i] = _GET_FIELDS(s)
        _copy_plan(self._plan_position[i], s.plan_position)
        _copy_plan(self._plan_current[i], s.plan_current)
        self._status.append(s.status)
        self.last_t = t
        self.count = i + 1
        return self.count == self.capacity

    def take(self) -> Batch | None:
        """The buffered samples (None if there are none); the buffer starts over."""
        n = self.count
        if n == 0:
            return None
        scalars = self._scalars[:, :n]
        batch = Batch(
            scalars=scalars,
            time_ns=time_to_ns(scalars[0]),
            plan_position=self._plan_position[:n],
            plan_current=self._plan_current[:n],
            status=self._status,
        )
        self._status = []
        self.count = 0
        return batch


def _copy_plan(row: np.ndarray, plan: np.ndarray) -> None:
    n = len(plan)
    if n == row.shape[0]:
        row[:] = plan
    else:  # a controller without a plan, or a shorter one: NaN where absent
        m = min(n, row.shape[0])
        row[:m] = plan[:m]
        row[m:] = np.nan


class BufferedRecorder:
    """What both recorders share: samples are buffered and written a batch at a time, and close()
    writes the rest and the end of the log once. A subclass writes a batch (`_write`), the end
    (`_write_end`), releases its file whatever happened (`_release`) and may finish the file after
    that (`_complete`)."""

    def __init__(self, path: Path, info: RunInfo, flush_period_s: float) -> None:
        self.path = Path(path)
        self.info = info
        self._buffer = SampleBuffer(info, flush_period_s)
        self._samples = 0
        self._closed = False

    def sample(self, t: float, s: Signals) -> None:
        if self._closed:
            raise RecorderError(f"{type(self).__name__}({self.path}): sample after close")
        if self._buffer.append(t, s):
            self._write_taken()

    def close(self, summary: dict[str, Any] | None = None, error: str | None = None) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._write_taken()
            self._write_end(summary, error)
        finally:
            self._release()
        self._complete()

    def _write_taken(self) -> None:
        batch = self._buffer.take()
        if batch is not None:
            self._samples += len(batch)
            self._write(batch)

    def _write(self, batch: Batch) -> None:
        raise NotImplementedError

    def _write_end(self, summary: dict[str, Any] | None, error: str | None) -> None:
        raise NotImplementedError

    def _release(self) -> None:
        raise NotImplementedError

    def _complete(self) -> None:
        """After the file is released (nothing by default)."""
