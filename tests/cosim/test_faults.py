"""Fault injection with real processes and real signals: `cosim run` stopped by SIGINT, two SIGINTs
10 ms apart, SIGTERM, SIGHUP, SIGKILL of the command, SIGKILL of everything (then `cosim repair`),
and Ctrl-C while Python is still importing. After every fault: one line `Error: ...` (none for
SIGKILL), exit code 128 + the signal, a summary .json that says failed and why, both logs read back
by the project's readers and passing `rerun rrd verify`, `rerun mcap check` and `mcap`'s make_reader,
and nothing left in TMPDIR. Runs are signalled once their logs have grown (mid-run), never after a
fixed sleep alone.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest
from faults import LONG, Cosim, checkers_pass, checkers_refuse, logs, read_both, stopped_cleanly, wait_mid_run

from cosim import interrupts, master, scenario
from cosim.recorders import read_mcap_summary, read_rrd_summary


@pytest.fixture
def cosim(tmp_path):
    return Cosim(tmp_path)


@pytest.mark.parametrize(
    "signals",
    [
        [signal.SIGINT],
        [signal.SIGINT, signal.SIGINT],  # the second one 10 ms later, while the logs are finalised
        [signal.SIGTERM],
        [signal.SIGHUP],
        [signal.SIGTERM, signal.SIGTERM],
    ],
    ids=["SIGINT", "double-SIGINT", "SIGTERM", "SIGHUP", "double-SIGTERM"],
)
def test_a_stop_signal_stops_the_run_with_its_logs_whole(cosim, tmp_path, signals):
    stem = tmp_path / "run"
    proc = cosim.start("run", *LONG, "--out", str(stem))
    wait_mid_run(proc, stem)
    for signum in signals:
        proc.send_signal(signum)
        time.sleep(0.01)
    name = signal.Signals(signals[0]).name
    summary = stopped_cleanly(cosim, proc, stem, 128 + signals[0], f"interrupted by {name} at t = ")
    t_stop = float(summary["error"].removeprefix(f"interrupted by {name} at t = ").removesuffix(" s"))
    assert t_stop == pytest.approx(summary["steps"] * 0.01)
    assert read_mcap_summary(logs(stem)[1])["error"] == summary["error"]
    assert read_rrd_summary(logs(stem)[0])["error"] == summary["error"]


def test_sigkill_of_the_command_lets_the_run_finalise_its_logs(cosim, tmp_path):
    """The run is in a child of the command, which gets SIGTERM when the command dies (Linux)."""
    stem = tmp_path / "killed"
    proc = cosim.start("run", *LONG, "--out", str(stem))
    wait_mid_run(proc, stem)
    children = psutil.Process(proc.pid).children()
    assert len(children) == 1
    proc.send_signal(signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL and err == ""
    psutil.wait_procs(children, timeout=60)
    summary = read_json_summary(stem)
    assert summary["status"] == "failed" and summary["error"].startswith("interrupted by SIGTERM at t = ")
    rrd, mcap = read_both(stem)
    assert rrd["t"].size == mcap["t"].size == summary["steps"]
    checkers_pass(stem)
    assert cosim.tmp_left() == []


def read_json_summary(stem):
    import json

    return json.loads(logs(stem)[2].read_text())


def test_after_sigkill_of_everything_cosim_repair_restores_both_logs(cosim, tmp_path):
    stem = tmp_path / "cut"
    proc = cosim.start("run", *LONG, "--out", str(stem))
    wait_mid_run(proc, stem)
    everything = [psutil.Process(proc.pid), *psutil.Process(proc.pid).children(recursive=True)]
    for process in reversed(everything):  # the run first, as a power loss would
        process.send_signal(signal.SIGKILL)
    psutil.wait_procs(everything, timeout=60)
    _, err = proc.communicate(timeout=60)
    assert err == ""
    assert not logs(stem)[2].exists()  # nobody lived to write a summary
    checkers_refuse(stem)
    before_rrd, before_mcap = read_both(stem)  # the project's readers read the cut logs as they are

    repaired = cosim.run("repair", str(logs(stem)[0]), str(logs(stem)[1]))
    assert repaired.returncode == 0, repaired.stderr
    assert repaired.stdout.count(": repaired, kept ") == 2 and repaired.stderr == ""
    checkers_pass(stem)
    after_rrd, after_mcap = read_both(stem)
    for before, after in ((before_rrd, after_rrd), (before_mcap, after_mcap)):  # every complete sample kept
        assert after["t"].size == before["t"].size > 100
        assert (after["position_true"] == before["position_true"]).all()
    assert read_mcap_summary(logs(stem)[1])["error"].startswith("the log was cut off after t = ")
    assert read_rrd_summary(logs(stem)[0])["samples"] == after_rrd["t"].size

    again = cosim.run("repair", str(logs(stem)[0]), str(logs(stem)[1]))  # complete files stay as they are
    assert again.returncode == 0 and again.stdout.count("complete, left as it is") == 2

    # both processes died: their private folder stays until the next supervised run removes it
    assert [name.split("-")[:3] for name in cosim.tmp_left()] == [["cosim", "run", str(proc.pid)]]
    assert cosim.run("run", "--no-logs", "--set", "duration=0.1").returncode == 0
    assert cosim.tmp_left() == []


def test_repair_refuses_what_is_not_a_log(cosim, tmp_path):
    text = tmp_path / "notes.rrd"
    text.write_text("not a recording")
    result = cosim.run("repair", str(text))
    assert result.returncode == 1
    assert result.stderr.strip() == f"Error: {text}: not a Rerun recording (no RRF2 header)"
    result = cosim.run("repair", str(tmp_path / "missing.mcap"))
    assert result.returncode == 1 and result.stderr.strip() == f"Error: {tmp_path / 'missing.mcap'}: no such log file"


def test_ctrl_c_while_python_imports_is_one_line(cosim):
    """SIGINT as soon as the interpreter runs: during the imports of the command line, no traceback."""
    for delay in (0.2, 0.4, 0.8):
        proc = cosim.start("run", "--no-logs", *LONG)
        time.sleep(delay)  # the interpreter is still importing (the imports take about a second)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert "Traceback" not in err, err
        assert proc.returncode == 130, err
        # "while starting" during the imports of the entry point, else from the command line
        assert err.strip().splitlines()[0] in (
            "Error: interrupted by SIGINT while starting",
            "Error: interrupted by SIGINT",
        )
        assert len(err.strip().splitlines()) == 1, err
    assert cosim.tmp_left() == []


def test_the_console_script_loads_nothing_new_before_it_handles_stop_signals():
    """Until cosim.entry.main installs the handlers, a stop signal is Python's own KeyboardInterrupt,
    with a traceback: the script's imports (cosim, cosim.entry) load no module the interpreter had not
    (`typing` took 6.9 ms of that window; a SIGINT 0.06 s after the start under load landed in it)."""
    script = "import sys; before = set(sys.modules); import cosim.entry; print(*sorted(set(sys.modules) - before))"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["cosim", "cosim.entry"]


def test_a_stop_during_the_commands_imports_is_raised_once_they_are_done(tmp_path, monkeypatch):
    """The commands import numpy, scipy and fmpy inside interrupts.after_imports(): a SIGINT in the
    middle of an import does not land in the imported module's code, which finishes, and is raised
    as Interrupted at the end of the block."""
    module = "import os, signal\nos.kill(os.getpid(), signal.SIGINT)\nafter = [n * n for n in range(1000)]\n"
    (tmp_path / "signalled_while_imported.py").write_text(module, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    previous = {signum: signal.getsignal(signum) for signum in interrupts.STOP_SIGNALS}
    interrupts.install()
    try:
        with pytest.raises(interrupts.Interrupted) as stopped, interrupts.after_imports():
            import signalled_while_imported  # noqa: F401
        assert stopped.value.signum == signal.SIGINT
        assert len(sys.modules["signalled_while_imported"].after) == 1000  # the module ran to its end
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        sys.modules.pop("signalled_while_imported", None)


def test_a_stop_that_reaches_the_supervisor_as_the_run_ends_still_stops_it(tmp_path):
    """Ctrl-C just as an isolated run ends: the supervisor passes it on to a child that has written
    its outcome and exited (a zombie, which takes the signal and loses it), so the run came back as
    complete: exit 0, nothing said (test_ctrl_c_while_python_imports_is_one_line saw it once under
    load). It is now honoured as a stop that arrives while a complete run is finalised in one
    process: Interrupted (exit 130), the logs complete."""
    me, sent = psutil.Process(), []
    others = {c.pid for c in me.children()}  # the session's other processes (viewers, servers)

    def progress(done: int, steps: int) -> None:  # in the supervisor's loop, which passes stops on
        if done < steps or sent:
            return
        deadline = time.monotonic() + 60
        while True:
            run = [c for c in me.children() if c.pid not in others]  # the run's child
            if run and all(c.status() == psutil.STATUS_ZOMBIE for c in run):
                break
            assert time.monotonic() < deadline, "the child did not exit"
            time.sleep(0.001)
        sent.append(signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(interrupts.Interrupted) as stopped:
        master.run(scenario.load("motor"), logs=["mcap"], out=tmp_path / "run", isolated=True, progress=progress)
    assert sent and stopped.value.signum == signal.SIGINT
    summary = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))
    assert summary["status"] == "ok"
    logged = read_mcap_summary(tmp_path / "run.mcap")
    assert logged is not None and logged["error"] is None and logged["samples"] == 250


def test_logs_that_cannot_be_opened_after_the_fmu_was_extracted_leave_nothing(cosim):
    """The CLI refuses an unwritable --out before any work (exit 2). Past that check (the library
    call, or a folder that went away since) the recorders open after the FMU: one error, and the
    FMU's folder goes."""
    result = cosim.run("run", "--out", "/proc/nope/run")
    assert result.returncode == 2
    assert result.stderr.strip() == (
        "Error: --out: folder '/proc/nope' cannot be written: it cannot be created there; "
        "expected a folder you can write to"
    )
    script = (
        "from pathlib import Path\n"
        "from cosim import master, scenario\n"
        "try:\n"
        "    master.run(scenario.load('motor'), out=Path('/proc/nope/run'))\n"
        "except master.RecorderError as exc:\n"
        "    print(exc)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=cosim.env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == (
        "cannot write the logs /proc/nope/run.*: [Errno 2] No such file or directory: '/proc/nope'"
    )
    assert cosim.tmp_left() == []


def test_sigterm_to_a_sweep_worker_stops_the_sweep(cosim, tmp_path):
    out = tmp_path / "sweep"
    proc = cosim.start(
        "sweep", "motor", *LONG, "--vary", "plant.parameters.mass=5,5.5", "--workers", "1", "--out", str(out)
    )
    deadline = time.monotonic() + 120
    while not list(cosim.tmpdir.glob("cosim-worker-*/cosim-fmu-*")):  # the worker has extracted its FMU
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    time.sleep(0.5)  # its run is under way
    (worker,) = [p for p in psutil.Process(proc.pid).children() if "resource_tracker" not in " ".join(p.cmdline())]
    worker.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and err.strip() == "Error: interrupted by SIGTERM", err
    assert not worker.is_running()
    assert (out / "results.csv").read_text().count("\n") == 1  # the header only: the stopped run is not a row
    assert cosim.tmp_left() == []


def test_a_stop_signal_lost_in_an_import_callback_still_ends_with_one_line():
    """A signal that lands in a weakref callback of importlib (seen once in CI: 'Exception ignored in
    <function _get_module_lock.<locals>.cb>' with a traceback) cannot propagate; while starting, the
    console script's unraisable hook turns it into the one line and the signal's exit code."""
    code = (
        "import types; from cosim import entry, interrupts; "
        "entry._unraisable_while_starting(types.SimpleNamespace(exc_value=interrupts.Interrupted(15))); "
        "print('not reached')"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 143
    assert done.stderr == "Error: interrupted by SIGTERM while starting\n" and done.stdout == ""
