"""The viewer really shows a run: the bundled web viewer on loopback, in headless Chromium."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from cosim import viewer
from cosim.recorders.rrd import SERIES

CHROMIUM = Path("/usr/bin/chromium")
SCREENSHOT = Path(__file__).resolve().parents[2] / "logs" / "viewer-screenshot.png"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# The colours of the series the default blueprint shows: plots drawn with the run's data have them,
# the loading screen, the welcome screen and a blank page do not.
SERIES_COLOURS = sorted({colour for _, _, _, colour in SERIES if colour != (150, 150, 150)})


@contextmanager
def chromium_page(sync_api, profile: Path, route=None):
    """A page of the headless Debian Chromium (1600 x 1000), its profile in `profile`; `route`, if
    given, sees every request."""
    with sync_api.sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            str(profile),
            executable_path=str(CHROMIUM),
            args=CHROMIUM_ARGS,
            headless=True,
            viewport={"width": 1600, "height": 1000},
        )
        try:
            if route is not None:
                context.route("**/*", route)
            yield context.new_page()
        finally:
            context.close()


def series_pixels(png: bytes) -> dict[tuple[int, int, int], int]:
    """How many pixels of the screenshot have each series colour (within a small tolerance)."""
    from io import BytesIO

    from PIL import Image

    image = np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=np.int16)
    return {colour: int((np.abs(image - np.array(colour)).max(axis=-1) <= 12).sum()) for colour in SERIES_COLOURS}


def distinct_colours(png: bytes) -> int:
    from io import BytesIO

    from PIL import Image

    image = np.asarray(Image.open(BytesIO(png)).convert("RGB"))
    return len(np.unique(image.reshape(-1, 3) // 8, axis=0))


def test_free_port_is_on_loopback_and_files_are_checked(tmp_path):
    assert 0 < viewer.free_port() < 65536
    with pytest.raises(viewer.ViewerError, match="no such file"):
        viewer.serve_web(tmp_path / "missing.rrd")


def test_open_viewer_without_a_display_says_what_to_run(recorded_rrd, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    with pytest.raises(viewer.ViewerError, match=r"no display here .* run `rerun .*\.rrd` on a machine with a display"):
        viewer.open_viewer(recorded_rrd)


def test_web_viewer_listens_on_loopback_only(recorded_rrd):
    psutil = pytest.importorskip("psutil", reason="psutil lists the viewer's sockets")

    with viewer.serve_web(recorded_rrd) as web:
        listening = {
            (c.laddr.ip, c.laddr.port)
            for c in psutil.Process(web.process.pid).net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN
        }
        assert listening == {(viewer.LOOPBACK, web.port), (viewer.LOOPBACK, web.grpc_port)}
        assert web.url.startswith(f"http://127.0.0.1:{web.port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{web.grpc_port}")
    assert web.process.returncode is not None


@pytest.mark.slow
def test_the_web_viewer_draws_the_recording_with_the_default_blueprint(recorded_rrd, tmp_path):
    if not CHROMIUM.is_file():
        pytest.skip(f"{CHROMIUM} is missing: apt-get install chromium (Debian) to run the viewer test")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright drives the headless Chromium")

    outside: list[str] = []

    def loopback_only(route):  # the test and the viewer never reach the network
        host = route.request.url.split("/")[2].split(":")[0] if "://" in route.request.url else ""
        if route.request.url.startswith(("data:", "blob:")) or host in ("127.0.0.1", "localhost"):
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()

    SCREENSHOT.parent.mkdir(exist_ok=True)
    profile = tmp_path / "chromium-profile"
    with viewer.serve_web(recorded_rrd) as web, chromium_page(sync_api, profile, loopback_only) as page:
        console: list[str] = []
        page.on("console", lambda message: console.append(message.text))
        page.goto(web.url, wait_until="load", timeout=120_000)
        deadline = time.monotonic() + 240
        found: dict = {}
        while time.monotonic() < deadline:
            time.sleep(3)
            png = page.screenshot()
            found = series_pixels(png)
            if sum(n > 150 for n in found.values()) >= 4:  # four series colours drawn as plot lines
                break
        time.sleep(5)  # let the last frames of the layout settle
        png = page.screenshot(path=str(SCREENSHOT))
        found = series_pixels(png)
    drawn = sum(n > 150 for n in found.values())
    assert drawn >= 4, (
        f"the viewer did not draw the recording (series colours {found}, {distinct_colours(png)} distinct colours); "
        f"screenshot in {SCREENSHOT}; console: {console[-10:]}"
    )
    assert distinct_colours(png) > 50, f"a nearly uniform page: see {SCREENSHOT}"
    print(f"viewer screenshot: {SCREENSHOT}; blocked requests to the outside: {outside}")


def not_recordings(folder: Path, recorded: Path) -> dict[str, tuple[Path, str]]:
    """Files named .rrd that are no recording, with the reason the viewer gives."""
    text, cut, empty = folder / "text.rrd", folder / "cut.rrd", folder / "empty.rrd"
    text.write_text("hello\n")
    data = recorded.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    empty.write_bytes(b"")
    return {
        "text": (text, "Failed to decode frame: file too small to be an RRD"),
        "cut": (cut, "Failed to decode frame: Message payload"),
        "empty": (empty, "Failed to decode frame: file too small to be an RRD"),
    }


def test_a_file_that_is_not_a_recording_is_refused_in_one_line(recorded_rrd, tmp_path):
    from bad_inputs import cosim

    for path, reason in not_recordings(tmp_path, recorded_rrd).values():
        for args in (["--web"], []):
            result = cosim("view", *args, str(path))
            assert result.exit_code == 2, result.output
            (line,) = result.stderr.splitlines()
            assert line.startswith(f"Error: {path} is not a readable Rerun recording (Failed to read RRD file at ")
            assert reason in line and line.endswith("); expected a .rrd file")


def test_a_port_in_use_is_refused_before_the_server_starts(recorded_rrd):
    from bad_inputs import assert_error, cosim

    with socket.socket() as taken:
        taken.bind((viewer.LOOPBACK, 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = cosim("view", "--web", str(recorded_rrd), "--port", str(port))
    assert_error(result, f"port {port} is in use on 127.0.0.1; choose another --port")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_signal_stops_the_server_and_leaves_nothing(recorded_rrd, tmp_path, signum):
    """`cosim view --web` in a process of its own, stopped by a signal: the rerun server (in its own
    process group) goes too, its port is free again, and TMPDIR is empty."""
    psutil = pytest.importorskip("psutil", reason="psutil finds the server process")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp), "XDG_CACHE_HOME": str(tmp_path / "cache")}
    port = viewer.free_port()
    command = [sys.executable, "-m", "cosim", "view", "--web", str(recorded_rrd), "--port", str(port)]
    with subprocess.Popen(command, env=env, stderr=subprocess.PIPE, text=True) as process:
        assert process.stderr is not None
        first = process.stderr.readline()
        assert first.startswith(f"Web viewer of {recorded_rrd} at http://127.0.0.1:{port}/"), first
        (server,) = psutil.Process(process.pid).children()
        process.send_signal(signum)
        assert process.wait(timeout=30) == 0
        assert process.stderr.read() == "Stopping the web viewer\n"
    assert not server.is_running() or server.status() == psutil.STATUS_ZOMBIE
    with socket.socket() as s:
        s.bind((viewer.LOOPBACK, port))  # free again
    assert list(tmp.iterdir()) == []
