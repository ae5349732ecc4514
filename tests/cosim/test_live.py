"""`cosim run --live` and `--realtime`: the viewer process, the pacing, and a real browser watching."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.parse
from pathlib import Path

import numpy as np
import pytest

from cosim import master, scenario
from cosim.pacing import LoopClock, Pacer
from cosim.recorders import RecorderError, open_recorders, read_rrd
from tests.cosim.test_viewer import CHROMIUM, chromium_page

URL = re.compile(r"Live viewer at (http://127\.0\.0\.1:(\d+)/\?url=(\S+)) \(127\.0\.0\.1 only\)\n")
# Moves every 4 s, back and forth: each draws one vertical rise in the motion-time panel.
MOVES = "".join(
    f"\n[[moves]]\ntime = {t:g}\ntarget = {0.2 if i % 2 else 0.0}\nmotion_time = 0.6\n"
    for i, t in enumerate(np.arange(4.0, 40.0, 4.0))
)


def cosim(*args: str, tmpdir: Path, env: dict[str, str] | None = None, **popen: object) -> subprocess.Popen[str]:
    """`cosim ARGS` as a process, without a display (so the web viewer) unless `env` has one, TMPDIR
    in `tmpdir`."""
    import models

    models.ensure_fmu("linear_motor", 2)  # built here: the run would say so on stderr
    no_display = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env = dict(no_display if env is None else env)
    tmpdir.mkdir(exist_ok=True)
    env["TMPDIR"] = str(tmpdir)
    return subprocess.Popen([sys.executable, "-m", "cosim", *args], env=env, text=True, stderr=subprocess.PIPE, **popen)  # type: ignore[call-overload]


def viewer_processes(grpc_port: str) -> list[object]:
    psutil = pytest.importorskip("psutil")
    found = []
    for p in psutil.process_iter(["cmdline"]):
        cmdline = p.info["cmdline"] or []
        if "--port" in cmdline and grpc_port in cmdline:
            found.append(p)
    return found


def grpc_port_of(url: str) -> str:
    inner = urllib.parse.unquote(url.split("?url=", 1)[1])
    found = re.fullmatch(r"rerun\+http://127\.0\.0\.1:(\d+)/proxy", inner)
    assert found, inner
    return found.group(1)


def test_the_pacer_counts_the_samples_that_miss_their_deadline():
    now = [0.0]
    work = {2: 0.03, 5: 0.012}  # the wall time of each sample's work; the others take 0.001 s

    def sleep(seconds):
        assert seconds >= 0
        now[0] += seconds

    pacer = Pacer(dt=0.01, factor=1.0, clock=lambda: now[0], sleep=sleep)
    releases = []
    for k in pacer.paced(8):
        releases.append(now[0])
        now[0] += work.get(k, 0.001)
    assert pacer.misses == 2
    # on time: 10 ms apart; a late sample releases the next one at once, and the schedule restarts there
    assert np.allclose(np.diff(releases), [0.01, 0.01, 0.03, 0.01, 0.01, 0.012, 0.01])
    assert Pacer(dt=0.01, factor=2.0).period == 0.005
    with pytest.raises(ValueError, match="positive"):
        Pacer(dt=0.01, factor=0.0)


def test_the_loop_clock_runs_from_its_start_or_from_its_creation():
    now = [10.0]
    clock = LoopClock(clock=lambda: now[0])
    now[0] = 12.5
    assert clock.elapsed() == 2.5  # never started: a loop that failed in its set-up
    clock.start()
    now[0] = 13.0
    assert clock.elapsed() == 0.5


def test_a_paced_run_has_the_same_values_and_counts_its_misses():
    s = scenario.load("paper", ["duration=0.5"])
    paced = master.run(s, logs=[], realtime=4.0)
    free = master.run(s, logs=[])
    assert isinstance(paced.summary.deadline_misses, int) and 0 <= paced.summary.deadline_misses <= 50
    assert free.summary.deadline_misses is None
    assert json.loads(free.summary.to_json())["deadline_misses"] is None
    for name, values in free.arrays.items():
        if name != "controller_time_s":
            assert np.array_equal(values, paced.arrays[name], equal_nan=True), name


def test_the_live_kind_needs_a_viewer(tmp_path, synthetic):
    with pytest.raises(RecorderError, match="log kind 'live': no live viewer is running"):
        open_recorders(["live"], tmp_path / "run", synthetic.info())


def test_live_run_streams_then_lingers_and_leaves_nothing(tmp_path):
    """A live run in a process without a display: the web viewer on 127.0.0.1 only, the files as
    always, the viewer kept after the run until Ctrl-C (exit 0), then no process and no file left."""
    psutil = pytest.importorskip("psutil")
    proc = cosim(
        "run",
        "paper",
        "--live",
        "--out",
        str(tmp_path / "run"),
        "--json",
        tmpdir=tmp_path / "tmp",
        stdout=subprocess.PIPE,
    )
    lines = []
    try:
        lines = [proc.stderr.readline() for _ in range(1)]
        found = URL.fullmatch(lines[0])
        assert found, lines
        port = grpc_port_of(found.group(1))
        lines.append(proc.stderr.readline())
        assert lines[1] == "Run done; the live viewer stays open until Ctrl-C\n"
        (viewer,) = viewer_processes(port)
        listening = {c.laddr.ip for c in viewer.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN}
        assert listening == {"127.0.0.1"}
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert err == "Stopping the live viewer\n"
    summary = json.loads(out)
    assert summary["deadline_misses"] is None
    assert {Path(p).name for p in summary["logs"].values()} == {"run.rrd", "run.mcap", "run.json"}
    assert read_rrd(tmp_path / "run.rrd")["t"].size == 250
    assert viewer_processes(port) == []
    assert list((tmp_path / "tmp").iterdir()) == []


def test_live_linger_and_no_logs(tmp_path):
    proc = cosim(
        "run",
        "paper",
        "--live",
        "--live-linger",
        "0.5",
        "--no-logs",
        "--realtime",
        "4",
        tmpdir=tmp_path / "tmp",
        stdout=subprocess.PIPE,
        cwd=tmp_path,
    )
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    lines = err.splitlines()
    assert URL.fullmatch(lines[0] + "\n"), lines
    assert lines[1:] == ["Run done; the live viewer stays open until 0.5 s or Ctrl-C", "Stopping the live viewer"]
    assert re.search(r"│ deadline misses \(--realtime\) +│ +\d+ of 250 samples │", out), out
    assert "log (" not in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tmp"] and list((tmp_path / "tmp").iterdir()) == []
    assert viewer_processes(grpc_port_of(URL.fullmatch(lines[0] + "\n").group(1))) == []


def motion_time_rises(png: bytes) -> int:
    """The moves drawn in panel (a), motion time T (top left of the default blueprint at 1600x1000):
    each request is a vertical rise of the blue line from 0 to the motion time, over 100 bluish
    pixels in one or two columns (antialiased); its diagonal fall, the zero line and the legend's dot
    have a few per column."""
    from io import BytesIO

    from PIL import Image

    image = np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=np.int16)
    h, w, _ = image.shape
    panel = image[int(0.06 * h) : int(0.26 * h), : w // 2]
    bluish = (panel[..., 2] - panel[..., 0] > 30).sum(axis=0)
    columns = np.flatnonzero(bluish[:-1] + bluish[1:] > 100)
    return int(np.count_nonzero(np.diff(columns) > 3) + 1) if columns.size else 0


def run_done(said: list[str]) -> bool:
    return any("Run done" in line for line in said)


def watch(page, said: list[str], later: Path) -> list[tuple[int, bool]]:
    """Screenshots of the live viewer: the first once a move is drawn, then every 5 s until more are
    (moves drawn, and whether the run was still going at that screenshot)."""
    shots: list[tuple[int, bool]] = []
    deadline = time.monotonic() + 180
    while not shots or shots[-1][0] == 0 and time.monotonic() < deadline:  # until a move is drawn
        time.sleep(1)
        shots = [(motion_time_rises(page.screenshot()), not run_done(said))]
    while len(shots) < 2 or shots[-1][0] <= shots[0][0] and time.monotonic() < deadline:
        time.sleep(5)  # the viewer may lag behind the run: it keeps the stream until Ctrl-C
        shots.append((motion_time_rises(page.screenshot(path=str(later))), not run_done(said)))
    return shots


def stop_after_the_run(proc: subprocess.Popen[str], said: list[str], reader: threading.Thread) -> None:
    """Let the run go to its end (the viewer then waits for Ctrl-C), then Ctrl-C."""
    deadline = time.monotonic() + 120
    while not run_done(said) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    reader.join(timeout=30)


def assert_same_recording(live_rrd: Path, alone_rrd: Path) -> None:
    """The same values, sample by sample, but the controller's wall time."""
    live, alone = read_rrd(live_rrd), read_rrd(alone_rrd)
    assert live.keys() == alone.keys() and live["t"].size == 4000
    for name in live:
        if name != "solve_time_s":
            assert np.array_equal(live[name], alone[name], equal_nan=True), name


@pytest.mark.slow
def test_a_browser_watches_the_plots_grow_and_the_file_is_the_same(tmp_path):
    if not CHROMIUM.is_file():
        pytest.skip(f"{CHROMIUM} is missing: apt-get install chromium (Debian) to run the live viewer test")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright drives the headless Chromium")
    file = tmp_path / "moves.toml"
    file.write_text(scenario.builtin_text("paper") + MOVES, encoding="utf-8")
    args = ["--set", "duration=40"]
    live_out = ["--live", "--realtime", "--out", str(tmp_path / "live")]
    proc = cosim("run", str(file), *args, *live_out, tmpdir=tmp_path / "tmp", stdout=subprocess.DEVNULL)
    said: list[str] = []  # its stderr, line by line, as it comes
    reader = threading.Thread(target=lambda: said.extend(iter(proc.stderr.readline, "")), daemon=True)
    try:
        found = URL.fullmatch(proc.stderr.readline())
        assert found
        reader.start()
        with chromium_page(sync_api, tmp_path / "chromium-profile") as page:
            page.goto(found.group(1), wait_until="load", timeout=120_000)
            shots = watch(page, said, tmp_path / "later.png")
    finally:
        stop_after_the_run(proc, said, reader)
    assert proc.returncode == 0, said
    assert said[-2:] == ["Run done; the live viewer stays open until Ctrl-C\n", "Stopping the live viewer\n"]
    (first, running), (last, _) = shots[0], shots[-1]
    assert running, f"the first screenshot came after the run ({shots})"
    assert 1 <= first < last, f"moves drawn: {shots}; see {tmp_path / 'later.png'}"
    alone = master.run(scenario.load(str(file), args[1:]), logs=["rrd"], out=tmp_path / "alone").summary.logs["rrd"]
    assert alone is not None
    assert_same_recording(tmp_path / "live.rrd", Path(alone))
    print(f"moves drawn in the live viewer, screenshots about 5 s apart (and the run still going): {shots}")


@pytest.fixture
def x_display(tmp_path):
    """A virtual X display (Xvfb), for the native viewer."""
    if not shutil.which("Xvfb"):
        pytest.skip("Xvfb is missing: apt-get install xvfb mesa-vulkan-drivers (Debian) to run the native viewer test")
    number = next(n for n in range(90, 200) if not Path(f"/tmp/.X11-unix/X{n}").exists())
    server = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while not Path(f"/tmp/.X11-unix/X{number}").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=30)


@pytest.mark.slow
def test_with_a_display_the_run_streams_to_the_native_viewer_until_its_window_closes(tmp_path, x_display):
    """(What the window draws is not checked: on Xvfb, software Vulkan presents a black window.)"""
    psutil = pytest.importorskip("psutil")
    env = {**os.environ, "DISPLAY": x_display}
    proc = cosim(
        "run", "paper", "--live", "--realtime", "--no-logs", tmpdir=tmp_path / "tmp", stdout=subprocess.PIPE, env=env
    )
    try:
        line = proc.stderr.readline()
        found = re.fullmatch(r"Live viewer: the Rerun window \(streaming on 127\.0\.0\.1:(\d+)\)\n", line)
        assert found, line
        (viewer,) = viewer_processes(found.group(1))
        listening = {c.laddr.ip for c in viewer.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN}
        assert listening == {"127.0.0.1"}
        assert proc.stderr.readline() == ("Run done; the live viewer stays open until Ctrl-C or the window closed\n")
        viewer.terminate()  # as closing its window does: the command ends without a Ctrl-C
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert err == "Stopping the live viewer\n"
    assert "deadline misses (--realtime)" in out
    assert viewer_processes(found.group(1)) == []
    assert list((tmp_path / "tmp").iterdir()) == []


def test_a_viewer_that_goes_away_ends_the_stream_not_the_run(tmp_path):
    from cosim.recorders.live import LiveViewer

    with LiveViewer.start("web") as live:
        closer = threading.Timer(0.8, live.process.kill)  # as if its window were closed mid-run
        closer.start()
        result = master.run(scenario.load("paper"), logs=["rrd", "live"], out=tmp_path / "run", realtime=1.0)
        closer.join()
        assert live.wait(5) == "closed"
    assert result.summary.status == "ok"
    assert read_rrd(tmp_path / "run.rrd")["t"].size == 250
    assert not live.folder.exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--live-linger", "3"], "Error: --live-linger: expected --live with it\n"),
        (["--realtime", "0"], "Error: Invalid value for '--realtime': 0.0 is not in the range x>0.\n"),
        (["--realtime", "fast"], "Error: Invalid value for '--realtime': 'fast' is not a valid float range.\n"),
    ],
)
def test_bad_live_and_realtime_options(args, message):
    from click.testing import CliRunner

    from cosim.cli import cli

    result = CliRunner().invoke(cli, ["run", "paper", "--no-logs", *args], catch_exceptions=False)
    assert (result.exit_code, result.stdout, result.stderr) == (2, "", message)


def test_realtime_without_a_factor_is_real_time_and_the_json_counts_the_misses():
    from click.testing import CliRunner

    from cosim.cli import cli

    result = CliRunner().invoke(
        cli, ["run", "paper", "--set", "duration=0.3", "--no-logs", "--json", "--realtime"], catch_exceptions=False
    )
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert isinstance(summary["deadline_misses"], int) and 0 <= summary["deadline_misses"] <= summary["steps"] == 30
    assert summary["wall_time_s"] >= 0.3 - 1e-6  # by construction: every sample lasts at least its period


def test_a_killed_run_leaves_no_viewer_behind(tmp_path):
    proc = cosim("run", "paper", "--live", "--no-logs", tmpdir=tmp_path / "tmp", stdout=subprocess.DEVNULL)
    try:
        found = URL.fullmatch(proc.stderr.readline())
        assert found
        port = grpc_port_of(found.group(1))
        assert proc.stderr.readline().startswith("Run done")
        (viewer,) = viewer_processes(port)
    finally:
        proc.kill()  # no Ctrl-C, no clean-up in the process: the viewer ends with it all the same
        proc.communicate(timeout=60)
    viewer.wait(timeout=30)
    assert viewer_processes(port) == []
