"""A run streamed to a Rerun viewer while it goes (`cosim run --live`), besides its files.

`LiveViewer` starts the viewer of the installed rerun-sdk as a child process that listens on
127.0.0.1 only: the native viewer where there is a display (DISPLAY or WAYLAND_DISPLAY, off Linux
always), else the web viewer (`rerun --serve-web`), whose page address `url` is to be opened in a
browser on this machine. The viewer process hosts the gRPC server the run streams to and keeps what
it received, so that a page opened late, or reloaded, still gets the whole run. Its analytics are
off through a private config folder in a temporary folder of its own, which `stop()` removes with
the process.

`LiveRecorder` is the recorder of kind "live" (`open_recorders(["rrd", "mcap", "live"], ...)`): the
Rerun recorder's encoding, entities and blueprint, sent to the active viewer instead of a file, in
batches of `LIVE_FLUSH_PERIOD_S` simulated seconds so that the plots grow smoothly.

    with LiveViewer.start() as live:      # the viewer, active for the recorders of kind "live"
        print(live.url)                   # the web page (None for the native window)
        master.run(scenario, logs=["rrd", "mcap", "live"])
        live.wait(linger_s=None)          # until Ctrl-C or the window is closed
"""

from __future__ import annotations

import contextlib
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
import uuid
from pathlib import Path
from typing import Any, Literal

import rerun as rr

from cosim.recorders.base import Batch, BufferedRecorder, RecorderError
from cosim.recorders.rrd import RerunRecorder
from cosim.recorders.rrd_layout import APPLICATION_ID, default_blueprint
from cosim.recorders.rrd_sink import CLOSE_TIMEOUT_S, FLUSH_TIMEOUT_S
from cosim.signals import RunInfo

# Simulated seconds per batch sent to the viewer: 10 updates per second at real time.
LIVE_FLUSH_PERIOD_S = 0.1
_STARTUP_S = 60.0

Mode = Literal["native", "web"]


def viewer_mode() -> Mode:
    """The viewer to start: "native" where a window can be opened (a display and the rerun binary),
    else "web"."""
    from cosim import viewer

    try:
        viewer.rerun_command()
    except viewer.ViewerError:
        return "web"  # start() says that the rerun command is missing
    return "native" if viewer.has_display() else "web"


class LiveViewer:
    """A running viewer for live runs; `grpc_url` is where recordings are streamed, `url` the web page
    (None for the native viewer). Use `LiveViewer.start()` as a context manager."""

    active: LiveViewer | None = None  # the one the recorders of kind "live" stream to

    def __init__(self, mode: Mode, process: subprocess.Popen[bytes], folder: Path, grpc_port: int, web_port: int):
        self.mode = mode
        self.process = process
        self.folder = folder
        self.grpc_port = grpc_port
        self.grpc_url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        self.web_port = web_port if mode == "web" else None
        quoted = urllib.parse.quote(self.grpc_url, safe="")
        self.url = f"http://127.0.0.1:{web_port}/?url={quoted}" if mode == "web" else None

    @classmethod
    def start(cls, mode: Mode | None = None) -> LiveViewer:
        """Start the viewer (`mode` None: `viewer_mode()`); returns once it accepts recordings."""
        from cosim import viewer

        mode = mode or viewer_mode()
        folder = Path(tempfile.mkdtemp(prefix="cosim-live-"))
        try:
            env = _private_env(folder)
            grpc_port, web_port = viewer.free_port(), viewer.free_port()
            command = [*viewer.rerun_command(), "--bind", viewer.LOOPBACK, "--port", str(grpc_port)]
            if mode == "web":
                command += ["--serve-web", "--web-viewer-port", str(web_port)]
            with open(folder / "viewer.log", "wb") as log:
                process = subprocess.Popen(
                    command,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                    env=env,
                    preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
                )
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        live = cls(mode, process, folder, grpc_port, web_port)
        try:
            live._wait_ready()
        except BaseException:
            live.stop()
            raise
        return live

    def _wait_ready(self) -> None:
        from cosim.viewer import ViewerError

        deadline = time.monotonic() + _STARTUP_S
        while not (_accepts(self.grpc_port) and (self.web_port is None or _answers(self.web_port))):
            if self.process.poll() is not None:
                raise ViewerError(f"the live viewer exited with {self.process.returncode}: {self.log_tail()}")
            if time.monotonic() > deadline:
                raise ViewerError(f"the live viewer did not listen on 127.0.0.1:{self.grpc_port} in {_STARTUP_S:g} s")
            time.sleep(0.1)

    def log_tail(self) -> str:
        path = self.folder / "viewer.log"
        return path.read_text(errors="replace")[-2000:] if path.is_file() else ""

    def wait(self, linger_s: float | None = None) -> str:
        """Keep the viewer until Ctrl-C, the viewer's exit (its window closed), or `linger_s` seconds
        (None: no limit). Returns why it stopped waiting: "interrupted", "closed" or "timeout"."""
        deadline = None if linger_s is None else time.monotonic() + linger_s
        try:
            while deadline is None or time.monotonic() < deadline:
                if self.process.poll() is not None:
                    return "closed"
                time.sleep(0.1)
        except KeyboardInterrupt:
            return "interrupted"
        return "timeout"

    def stop(self) -> None:
        """End the viewer process and remove its temporary folder; idempotent."""
        if LiveViewer.active is self:
            LiveViewer.active = None
        for end in (self.process.terminate, self.process.kill):  # kill if it outlasts 10 s of terminate
            if self.process.poll() is None:
                end()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.process.wait(timeout=10)
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> LiveViewer:
        LiveViewer.active = self
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _die_with_parent() -> None:
    """In the viewer process before it starts (Linux): SIGTERM when the thread that started it ends,
    however it ends (even killed), so that no viewer is left behind. (Start it from a thread that
    lives as long as the viewer should: the main thread, as the CLI does.)"""
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1: PR_SET_PDEATHSIG


def _private_env(folder: Path) -> dict[str, str]:
    """The environment of the viewer: its config (analytics disabled) in `folder`, not the user's."""
    import os

    from cosim.viewer import ViewerError, rerun_command

    env = {**os.environ, "XDG_CONFIG_HOME": str(folder / "config"), "TMPDIR": str(folder)}
    done = subprocess.run([*rerun_command(), "analytics", "disable"], env=env, capture_output=True, timeout=60)
    if done.returncode != 0:
        raise ViewerError(f"`rerun analytics disable` failed ({done.returncode}): {done.stderr.decode().strip()}")
    return env


def _accepts(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=1):
            return True
    except OSError:
        return False


def _answers(port: int) -> bool:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as response:
            return bool(response.status == 200)
    except OSError:
        return False


class LiveRecorder(RerunRecorder):
    """The run streamed to `LiveViewer.active`, as the .rrd file holds it (same entities, series and
    blueprint); `path` names nothing written. Closing it ends the stream, not the viewer."""

    def __init__(self, path: Path, info: RunInfo, *, flush_period_s: float = LIVE_FLUSH_PERIOD_S) -> None:
        live = LiveViewer.active
        if live is None:
            raise RecorderError("log kind 'live': no live viewer is running (open one: `with LiveViewer.start():`)")
        BufferedRecorder.__init__(self, path, info, flush_period_s)  # RerunRecorder's, without its file
        self._flush_timeout_s, self._close_timeout_s = FLUSH_TIMEOUT_S, CLOSE_TIMEOUT_S
        self._given_up: str | None = None
        self._last_status = None
        self._batches = 0
        self._recording_id = str(uuid.uuid4())
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=self._recording_id, send_properties=True)
        self._lost: str | None = None  # why the viewer stopped taking the stream
        try:
            self._rec.connect_grpc(live.grpc_url, default_blueprint=default_blueprint())
            self._write_header()
        except RuntimeError as exc:  # the SDK's error when the viewer does not take the stream
            self._rec.disconnect()
            raise RecorderError(f"the live viewer at {live.grpc_url} does not take the run: {exc}") from exc

    # A viewer that goes away during the run (its window closed) ends the stream, not the run.
    def _write(self, batch: Batch) -> None:
        if self._lost is None:
            try:
                super()._write(batch)
            except RuntimeError as exc:
                self._lost = str(exc)

    def _write_end(self, summary: dict[str, Any] | None, error: str | None) -> None:
        if self._lost is None:
            with contextlib.suppress(RuntimeError):
                super()._write_end(summary, error)

    def _release(self) -> None:
        with contextlib.suppress(RuntimeError):
            super()._release()

    def _complete(self) -> None:
        """Nothing to finish: no file."""
