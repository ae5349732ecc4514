"""Show a recorded .rrd in the Rerun viewer bundled with rerun-sdk: native, or web on loopback.

Both run the `rerun` command line of the installed rerun-sdk with its analytics off: in a private
config folder (in the user cache, `~/.cache/offset-free-eompc/rerun-config`) in which `rerun
analytics disable` has been run, so the user's own Rerun settings are neither used nor changed.

A file is read through before it is shown: one that is not a recording, or is cut inside a message,
is refused. The web server runs in a process group of its own, stopped (the whole group) when the
viewer stops, on Ctrl-C, SIGTERM or SIGHUP; its output goes to an unnamed temporary file, so nothing
is left in TMPDIR. A port that is taken is refused before the server starts.

    handle = serve_web(Path("logs/paper-offset-free-eompc.rrd"))
    print(handle.url)   # open in a browser on this machine
    handle.stop()
"""

from __future__ import annotations

import contextlib
import errno
import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from cosim.errors import FailureError, InputError

LOOPBACK = "127.0.0.1"


class ViewerError(FailureError):
    """The viewer cannot be started (no display, no rerun command) or stopped on its own: exit code 1."""


class ViewerInputError(ViewerError, InputError):
    """Bad input for the viewer (a missing file, not a recording, a port taken): exit code 2."""

    exit_code = InputError.exit_code


def rerun_command() -> list[str]:
    """The `rerun` command line of the rerun-sdk installed with this Python.

    The binary itself rather than the `rerun` script, which runs it as a child process: stopping the
    script would leave the viewer running.
    """
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.submodule_search_locations:
        for folder in spec.submodule_search_locations:
            binary = Path(folder) / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
            if binary.is_file():
                return [str(binary)]
    found = shutil.which("rerun")
    if found:
        return [found]
    raise ViewerError("the rerun command line is not installed (pip install rerun-sdk)")


def config_home() -> Path:
    """The private config folder of the `rerun` processes started here (in the user cache)."""
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "offset-free-eompc" / "rerun-config"


def rerun_env() -> dict[str, str]:
    """The environment for a `rerun` process: analytics disabled in a private config folder."""
    folder = config_home()
    env = {**os.environ, "XDG_CONFIG_HOME": str(folder)}
    if not (folder / "rerun" / "analytics.json").is_file():
        folder.mkdir(parents=True, exist_ok=True)
        result = subprocess.run(
            [*rerun_command(), "analytics", "disable"], env=env, capture_output=True, text=True, timeout=60
        )
        if result.returncode != 0 or not (folder / "rerun" / "analytics.json").is_file():
            raise ViewerError(f"`rerun analytics disable` failed ({result.returncode}): {result.stderr.strip()}")
    return env


def free_port() -> int:
    """A TCP port free on the loopback interface right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOOPBACK, 0))
        port: int = s.getsockname()[1]
        return port


def _check_file(path: Path) -> Path:
    """`path`, a .rrd recording that reads through to its end (a footer is not required: a run that
    was killed leaves none)."""
    path = Path(path)
    if not path.is_file():
        raise ViewerInputError(f"recording {path}: no such file")
    import warnings

    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="RRD file has no footer")
            chunks = RrdReader(path).stream().to_chunks()
    except Exception as exc:  # rerun raises RuntimeError, ValueError, ... on a file it cannot decode
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ViewerInputError(f"{path} is not a readable Rerun recording ({reason}); expected a .rrd file") from None
    if not chunks:
        raise ViewerInputError(f"{path} holds no data; expected a .rrd file with a recording")
    return path


def _check_port(port: int, option: str) -> None:
    """`port` can be listened on at 127.0.0.1 (so that another server's answer is not taken for ours)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((LOOPBACK, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise ViewerInputError(f"port {port} is in use on {LOOPBACK}; choose another {option}") from None
            raise ViewerInputError(f"port {port} cannot be used on {LOOPBACK}: {exc.strerror}") from None


@dataclass
class WebViewer:
    """A running web viewer: `url` to open in a browser; `stop()` ends it (its whole process group)."""

    process: subprocess.Popen[bytes]
    url: str
    port: int
    grpc_port: int
    output: IO[bytes]  # what the server printed (an unnamed temporary file)

    def log_text(self) -> str:
        """The server's output so far (its last 2000 characters)."""
        self.output.flush()
        self.output.seek(0)
        return self.output.read().decode(errors="replace")[-2000:]

    def stop(self) -> None:
        if self.process.poll() is None:
            _signal_group(self.process, signal.SIGTERM)
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                _signal_group(self.process, signal.SIGKILL)
                self.process.wait(timeout=10)
        _signal_group(self.process, signal.SIGKILL)  # anything the server started and left behind
        self.output.close()

    def __enter__(self) -> WebViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _signal_group(process: subprocess.Popen[bytes], signum: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(process.pid, signum)  # the server leads its own process group (start_new_session)


def serve_web(path: Path, port: int | None = None, ws_port: int | None = None, timeout_s: float = 30.0) -> WebViewer:
    """Serve `path` with the bundled web viewer on 127.0.0.1 only; returns once it answers.

    `port` is the HTTP port of the viewer page, `ws_port` the gRPC port the page streams the
    recording from (free ports when None). Example: `serve_web(Path("logs/run.rrd"), port=9090)`.
    """
    path = _check_file(path)
    for given, option in ((port, "--port"), (ws_port, "gRPC port")):
        if given:
            _check_port(given, option)
    port = port or free_port()
    ws_port = ws_port or free_port()
    command = [*rerun_command(), str(path), "--serve-web", "--bind", LOOPBACK]
    command += ["--web-viewer-port", str(port), "--port", str(ws_port)]
    env = rerun_env()
    output = tempfile.TemporaryFile(prefix="cosim-web-viewer-")  # noqa: SIM115  # closed by WebViewer.stop
    process = subprocess.Popen(
        command, stdout=output, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env, start_new_session=True
    )
    grpc_url = f"rerun+http://{LOOPBACK}:{ws_port}/proxy"
    url = f"http://{LOOPBACK}:{port}/?url={urllib.parse.quote(grpc_url, safe='')}"
    viewer = WebViewer(process, url, port, ws_port, output)
    try:
        _wait_until_served(viewer, timeout_s)
    except BaseException:
        viewer.stop()
        raise
    return viewer


def _wait_until_served(viewer: WebViewer, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        if viewer.process.poll() is not None:
            log = viewer.log_text()
            if "Address already in use" in log:
                raise ViewerInputError(f"port {viewer.port} or {viewer.grpc_port} is in use on {LOOPBACK}")
            raise ViewerError(f"rerun --serve-web exited with {viewer.process.returncode}: {_last_line(log)}")
        try:
            with urllib.request.urlopen(f"http://{LOOPBACK}:{viewer.port}/", timeout=2) as response:
                if response.status == 200 and viewer.process.poll() is None:
                    return
        except OSError:
            pass
        if time.monotonic() > deadline:
            raise ViewerError(
                f"the web viewer did not answer on http://{LOOPBACK}:{viewer.port} within {timeout_s:g} s"
            )
        time.sleep(0.2)


def _last_line(log: str) -> str:
    lines = [line.strip() for line in log.splitlines() if line.strip()]
    return lines[-1] if lines else "no output"


def has_display() -> bool:
    """Whether a native window can be opened here (an X11 or Wayland display, or not Linux)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_viewer(path: Path) -> subprocess.Popen[bytes]:
    """Open `path` in the native Rerun viewer; without a display, say what to run instead."""
    path = _check_file(path)
    if not has_display():
        raise ViewerError(
            f"no display here (DISPLAY and WAYLAND_DISPLAY are not set) for the native viewer; "
            f"run `rerun {path}` on a machine with a display, or serve it here with "
            f"`cosim view --web {path}` and open the printed address"
        )
    return subprocess.Popen([*rerun_command(), str(path)], stdin=subprocess.DEVNULL, env=rerun_env())


class _Stop(Exception):
    """SIGTERM or SIGHUP while serving."""


def serve_forever(
    path: Path, port: int | None = None, ws_port: int | None = None, echo: Callable[[str], object] = print
) -> None:
    """Serve `path` on 127.0.0.1 (see `serve_web`), tell the address through `echo`, until Ctrl-C,
    SIGTERM or SIGHUP; the server is stopped in every case."""

    def stop(signum: int, frame: object) -> None:
        raise _Stop(signal.Signals(signum).name)

    previous = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGHUP)}
    viewer = None
    try:
        viewer = serve_web(path, port=port, ws_port=ws_port)
        echo(f"Web viewer of {path} at {viewer.url} (127.0.0.1 only; Ctrl-C to stop)")
        returncode = viewer.process.wait()
        if returncode != 0:
            raise ViewerError(f"the web viewer exited with {returncode}: {_last_line(viewer.log_text())}")
    except (KeyboardInterrupt, _Stop):
        echo("Stopping the web viewer")
    finally:
        if viewer is not None:
            viewer.stop()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
