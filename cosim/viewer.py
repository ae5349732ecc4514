"""Show a recorded .rrd in the Rerun viewer bundled with rerun-sdk: native, or web on loopback.

Both run the `rerun` command line of the installed rerun-sdk with its analytics off: in a private
config folder in which `rerun analytics disable` has been run, so the user's own Rerun settings
are neither used nor changed.

    handle = serve_web(Path("logs/paper-offset-free-eompc.rrd"))
    print(handle.url)   # open in a browser on this machine
    handle.stop()
"""

from __future__ import annotations

import importlib.util
import os
import shutil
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

from cosim.errors import FailureError

LOOPBACK = "127.0.0.1"


class ViewerError(FailureError):
    """The viewer cannot be started (no display, no rerun command, a port taken, a missing file)."""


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


_CONFIG_HOME: Path | None = None


def rerun_env() -> dict[str, str]:
    """The environment for a `rerun` process: analytics disabled in a private config folder."""
    global _CONFIG_HOME
    if _CONFIG_HOME is None:
        folder = Path(tempfile.mkdtemp(prefix="cosim-rerun-config-"))
        env = {**os.environ, "XDG_CONFIG_HOME": str(folder)}
        result = subprocess.run(
            [*rerun_command(), "analytics", "disable"], env=env, capture_output=True, text=True, timeout=60
        )
        if result.returncode != 0 or not (folder / "rerun" / "analytics.json").is_file():
            raise ViewerError(f"`rerun analytics disable` failed ({result.returncode}): {result.stderr.strip()}")
        _CONFIG_HOME = folder
    return {**os.environ, "XDG_CONFIG_HOME": str(_CONFIG_HOME)}


def free_port() -> int:
    """A TCP port free on the loopback interface right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOOPBACK, 0))
        port: int = s.getsockname()[1]
        return port


def _check_file(path: Path) -> Path:
    path = Path(path)
    if not path.is_file():
        raise ViewerError(f"recording {path}: no such file")
    return path


@dataclass
class WebViewer:
    """A running web viewer: `url` to open in a browser; `stop()` ends it."""

    process: subprocess.Popen[bytes]
    url: str
    port: int
    grpc_port: int
    log: Path

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)

    def __enter__(self) -> WebViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve_web(path: Path, port: int | None = None, ws_port: int | None = None, timeout_s: float = 30.0) -> WebViewer:
    """Serve `path` with the bundled web viewer on 127.0.0.1 only; returns once it answers.

    `port` is the HTTP port of the viewer page, `ws_port` the gRPC port the page streams the
    recording from (free ports when None). Example: `serve_web(Path("logs/run.rrd"), port=9090)`.
    """
    path = _check_file(path)
    port = port or free_port()
    ws_port = ws_port or free_port()
    log = Path(tempfile.mkstemp(prefix="cosim-web-viewer-", suffix=".log")[1])
    command = [
        *rerun_command(),
        str(path),
        "--serve-web",
        "--bind",
        LOOPBACK,
        "--web-viewer-port",
        str(port),
        "--port",
        str(ws_port),
    ]
    with open(log, "wb") as out:
        process = subprocess.Popen(
            command, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=rerun_env()
        )
    grpc_url = f"rerun+http://{LOOPBACK}:{ws_port}/proxy"
    viewer = WebViewer(
        process, f"http://{LOOPBACK}:{port}/?url={urllib.parse.quote(grpc_url, safe='')}", port, ws_port, log
    )
    deadline = time.monotonic() + timeout_s
    while True:
        if process.poll() is not None:
            raise ViewerError(
                f"rerun --serve-web exited with {process.returncode}: {log.read_text(errors='replace')[-2000:]}"
            )
        try:
            with urllib.request.urlopen(f"http://{LOOPBACK}:{port}/", timeout=2) as response:
                if response.status == 200:
                    return viewer
        except OSError:
            pass
        if time.monotonic() > deadline:
            viewer.stop()
            raise ViewerError(f"the web viewer did not answer on http://{LOOPBACK}:{port} within {timeout_s:g} s")
        time.sleep(0.2)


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


def serve_forever(
    path: Path, port: int | None = None, ws_port: int | None = None, echo: Callable[[str], object] = print
) -> None:
    """Serve `path` on 127.0.0.1 (see `serve_web`), tell the address through `echo`, until Ctrl-C."""
    viewer = serve_web(path, port=port, ws_port=ws_port)
    try:
        echo(f"Web viewer of {path} at {viewer.url} (127.0.0.1 only; Ctrl-C to stop)")
        returncode = viewer.process.wait()
        if returncode != 0:
            raise ViewerError(
                f"the web viewer exited with {returncode}: {viewer.log.read_text(errors='replace')[-2000:]}"
            )
    except KeyboardInterrupt:
        echo("Stopping the web viewer")
    finally:
        viewer.stop()
