"""The MCAP recorder: JSON messages with JSON-schema channels that Foxglove plots as they are.

Topics (one message per control sample on each, `timestamp` = simulated time as {sec, nsec},
log_time = publish_time = simulated time in ns):
- `/position`: reference, measured, true, velocity, error (= reference - true), error_measured (m, m/s)
- `/current`: applied, min, max, target (u_ref) (A)
- `/disturbance`: acting, estimate (A)
- `/horizon`: N, K_star, motion_time_remaining (s)
- `/solver`: solve_time_s, qps, iterations, status
- `/plan`: dt, position (N_max + 1 values, m), current (N_max values, A); value k is at t + k * dt
- `/run_info` (first message) and `/summary` (last message: summary, error, samples); the run info
  is also the file's `run_info` metadata record.

Scalars are written with 17 significant digits, which read back as the same float64; NaN (a signal
that is absent) is written as null. Plans are written with 9 decimals (nm, nA). One zstd chunk per
`FLUSH_PERIOD_S` (0.5 s simulated), written by `mcap_chunks.ChunkWriter`.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
from pathlib import Path
from typing import Any, cast

import numpy as np

from cosim.jsonsafe import json_safe
from cosim.recorders.base import FLUSH_PERIOD_S, Batch, BufferedRecorder, time_to_ns
from cosim.recorders.json_numbers import fixed_words, format_fixed, null_nonfinite
from cosim.recorders.mcap_chunks import ChunkWriter
from cosim.signals import RunInfo

# The scalar topics: per line, topic, JSON key, field of Signals (or derived) and unit.
_TOPIC_TABLE = """
/position     reference              position_ref           m
/position     measured               position_measured      m
/position     true                   position_true          m
/position     velocity               velocity               m/s
/position     error                  error                  m, reference - true position
/position     error_measured         error_measured         m, reference - measured position
/current      applied                current                A
/current      min                    current_min            A
/current      max                    current_max            A
/current      target                 current_target         A, steady-state current u_ref
/disturbance  acting                 disturbance_acting     A
/disturbance  estimate               disturbance_estimate   A
/horizon      N                      horizon                samples
/horizon      K_star                 k_star                 samples to the requested arrival
/horizon      motion_time_remaining  motion_time_remaining  s
/solver       solve_time_s           solve_time_s           s, controller wall time
/solver       qps                    qps                    QPs solved this step
/solver       iterations             iterations             solver iterations this step
"""


def _topics(table: str) -> dict[str, tuple[tuple[str, str, str], ...]]:
    topics: dict[str, list[tuple[str, str, str]]] = {}
    for line in table.strip().splitlines():
        topic, key, field, unit = line.split(maxsplit=3)
        topics.setdefault(topic, []).append((key, field, unit))
    return {topic: tuple(keys) for topic, keys in topics.items()}


# topic -> ((JSON key, field of Signals or derived, unit), ...)
TOPICS: dict[str, tuple[tuple[str, str, str], ...]] = _topics(_TOPIC_TABLE)
FIELD_OF_KEY: dict[tuple[str, str], str] = {
    (topic, key): field for topic, keys in TOPICS.items() for key, field, _ in keys
}

_TIMESTAMP_SCHEMA = {
    "type": "object",
    "title": "time",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
}
_NUMBER = {"type": ["number", "null"]}


def _schema(title: str, properties: dict[str, dict[str, Any]]) -> bytes:
    schema = {
        "type": "object",
        "title": title,
        "properties": {"timestamp": _TIMESTAMP_SCHEMA, **properties},
    }
    return json.dumps(schema).encode()


def _schemas(info: RunInfo) -> dict[str, tuple[str, bytes]]:
    """Schema name and JSON schema of every topic."""
    out = {}
    for topic, keys in TOPICS.items():
        properties = {key: {**_NUMBER, "description": unit} for key, _, unit in keys}
        if topic == "/solver":
            properties["status"] = {"type": "string", "description": "the controller's status of this step"}
        out[topic] = (f"cosim{topic.replace('/', '.')}", _schema(topic, properties))
    plan_array = {"type": "array", "items": _NUMBER}
    out["/plan"] = (
        "cosim.plan",
        _schema(
            "/plan",
            {
                "dt": {"type": "number", "description": "s between plan values"},
                "position": {**plan_array, "description": f"m, N_max + 1 = {info.n_max + 1} values at t + k dt"},
                "current": {**plan_array, "description": f"A, N_max = {info.n_max} values at t + k dt"},
            },
        ),
    )
    out["/run_info"] = ("cosim.run_info", _schema("/run_info", {}))
    out["/summary"] = ("cosim.summary", _schema("/summary", {}))
    return out


class McapRecorder(BufferedRecorder):
    """Writes the run to an MCAP file of JSON messages, one chunk per batch of samples."""

    def __init__(self, path: Path, info: RunInfo, *, flush_period_s: float = FLUSH_PERIOD_S) -> None:
        super().__init__(path, info, flush_period_s)
        self._files = contextlib.ExitStack()  # both files live until close(), which closes the stack
        try:
            self._file = self._files.enter_context(open(self.path, "wb"))  # noqa: SIM115 - closed by self._files
            # The chunk index until close: unnamed (unlinked at once where the system allows), so a
            # process that dies leaves none behind.
            spool = tempfile.TemporaryFile(  # noqa: SIM115 - closed by self._files
                dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".index"
            )
            self._writer = ChunkWriter(self._file, self._files.enter_context(spool))
            self._channel: dict[str, int] = {}
            for topic, (name, schema) in _schemas(info).items():
                self._channel[topic] = self._writer.add_channel(topic, self._writer.add_schema(name, schema))
            self._sample_template_text = self._sample_template()
            self._sample_channels = np.array(
                [self._channel[t] for t in (*self._SCALAR_TOPICS, "/plan")], dtype=np.uint16
            )
            self._status_cache: dict[str, bytes] = {}
            self._dt_json = repr(float(info.dt)).encode()
            run_info = {
                "scenario": info.scenario,
                "controller": info.controller,
                "dt": info.dt,
                "fmu": info.fmu,
                "n_max": info.n_max,
                "scenario_toml": info.scenario_toml,
            }
            self._writer.add_metadata("run_info", {key: str(value) for key, value in run_info.items()})
            self._write_json("/run_info", 0, run_info)
        except BaseException:
            self._files.close()
            raise

    # The JSON of all scalar topics of one sample comes from one %-format: the integer seconds and
    # nanoseconds of the timestamp, then each key's value with 17 significant digits, which read back
    # as the same float64 (at half the cost of %r). /solver comes last; its status is added after.
    _SCALAR_TOPICS = ("/position", "/current", "/disturbance", "/horizon", "/solver")

    @classmethod
    def _sample_template(cls) -> str:
        bodies = []
        for topic in cls._SCALAR_TOPICS:
            keys = "".join(f',"{key}":%.17g' for key, _, _ in TOPICS[topic])
            bodies.append('{"timestamp":{"sec":%d,"nsec":%d}' + keys + ("" if topic == "/solver" else "}"))
        return "\x00".join(bodies)

    def _write_json(self, topic: str, time_ns: int, body: dict[str, Any]) -> None:
        message = json_safe({"timestamp": {"sec": time_ns // 1_000_000_000, "nsec": time_ns % 1_000_000_000}, **body})
        self._writer.write_chunk([self._channel[topic]], [time_ns], [json.dumps(message).encode()])

    def _status_json(self, status: str) -> bytes:
        text = self._status_cache.get(status)
        if text is None:
            text = self._status_cache[status] = b',"status":' + json.dumps(status).encode() + b"}"
        return text

    def _encode(self, batch: Batch) -> list[bytes]:
        """The JSON messages of the batch: per sample, one per topic in `self._topics` order."""
        n = len(batch)
        sec, nsec = np.divmod(batch.time_ns, 1_000_000_000)
        columns = []
        for topic in self._SCALAR_TOPICS:
            columns += [sec, nsec] + [batch.field(field) for _, field, _ in TOPICS[topic]]
        rows = np.vstack(columns).T.tolist()
        template = self._sample_template_text
        text = null_nonfinite("\x00".join([template % tuple(row) for row in rows]))
        messages = text.encode().split(b"\x00")
        k = len(self._SCALAR_TOPICS)
        status = self._status_json
        messages[k - 1 :: k] = [body + status(s) for body, s in zip(messages[k - 1 :: k], batch.status, strict=True)]
        # /plan: the timestamp again, dt, and the plans as fixed-point arrays
        p_len, c_len = batch.plan_position.shape[1], batch.plan_current.shape[1]
        words = fixed_words(np.hstack([batch.plan_position, batch.plan_current])) if p_len and c_len else None
        if words is not None:
            raw = memoryview(words.tobytes())
            row = 16 * (p_len + c_len)
            views = [
                (raw[i * row : i * row + 16 * p_len - 2], raw[i * row + 16 * p_len : (i + 1) * row - 2])
                for i in range(n)
            ]
            plans = cast(list[tuple[bytes, bytes]], views)  # memoryviews: %b takes any buffer
        else:
            plans = list(zip(format_fixed(batch.plan_position), format_fixed(batch.plan_current), strict=True))
        plan_messages = [
            b'{"timestamp":{"sec":%d,"nsec":%d},"dt":%s,"position":[%b],"current":[%b]}'
            % (s_, ns_, self._dt_json, p, c)
            for s_, ns_, (p, c) in zip(sec.tolist(), nsec.tolist(), plans, strict=True)
        ]
        out: list[bytes] = []
        for i in range(n):
            out += messages[k * i : k * (i + 1)]
            out.append(plan_messages[i])
        return out

    def _write(self, batch: Batch) -> None:
        datas = self._encode(batch)
        channels = np.tile(self._sample_channels, len(batch))
        log_times = np.repeat(batch.time_ns, len(self._sample_channels))
        self._writer.write_chunk(channels, log_times, datas)

    def _write_end(self, summary: dict[str, Any] | None, error: str | None) -> None:
        last_ns = int(time_to_ns(self._buffer.last_t)) if self._samples else 0
        self._write_json("/summary", last_ns, {"summary": summary, "error": error, "samples": self._samples})
        self._writer.finish()

    def _release(self) -> None:
        self._files.close()
