"""Faults of the FMU itself, with real processes: a copy of the linear motor FMU that dereferences
NULL (built from the shipped sources with a test-only wrapper, tests/cosim/crash/), in `cosim run` and
in a sweep; and FMUs that cannot be loaded. After each: one line, the documented exit code, what was
kept readable, nothing left in TMPDIR."""

from __future__ import annotations

import csv
import signal
import time
import zipfile

import psutil
import pytest
from crash.build import CRASH_MASS, CRASH_TIME, HANG_MASS, build_crashing_fmu
from faults import Cosim, checkers_pass, failed_summary, logs, one_error_line, read_both

import models
from cosim.recorders import read_mcap, read_mcap_summary, read_rrd_summary


@pytest.fixture
def cosim(tmp_path):
    return Cosim(tmp_path)


@pytest.fixture(scope="module")
def crashing_fmu(tmp_path_factory):
    return build_crashing_fmu(tmp_path_factory.mktemp("crashing-fmu"))


def run_with_mass(fmu, mass: float, stem) -> tuple[str, ...]:
    """`cosim run` of 5 s on the crashing FMU with the mass that triggers it (or not), logs at `stem`."""
    return (
        "run",
        "--fmu",
        str(fmu),
        "--set",
        f"plant.parameters.mass={mass}",
        "--set",
        "duration=5",
        "--out",
        str(stem),
    )


def test_an_fmu_that_crashes_is_named_with_the_simulated_time(cosim, tmp_path, crashing_fmu):
    stem = tmp_path / "crash"
    result = cosim.run(*run_with_mass(crashing_fmu, CRASH_MASS, stem))
    assert result.returncode == 1, result.stderr
    error = one_error_line(result.stderr, stem)
    assert error == f"the FMU {crashing_fmu.name} crashed the run (SIGSEGV) after the sample at t = {CRASH_TIME:g} s"
    summary = failed_summary(stem, error)
    assert summary["steps"] == round(CRASH_TIME / 0.01) + 1
    rrd, mcap = read_both(stem)  # repaired by the supervisor: every batch written before the crash
    assert rrd["t"][-1] == pytest.approx(1.99) and mcap["t"][-1] == pytest.approx(2.49)
    checkers_pass(stem)
    for stored in (read_mcap_summary(logs(stem)[1]), read_rrd_summary(logs(stem)[0])):
        assert stored["error"] == error and stored["summary"]["status"] == "failed"
    assert cosim.tmp_left() == []


def test_an_fmu_that_hangs_is_killed_at_the_third_ctrl_c(cosim, tmp_path, crashing_fmu):
    stem = tmp_path / "hang"
    proc = cosim.start(*run_with_mass(crashing_fmu, HANG_MASS, stem))
    deadline = time.monotonic() + 120
    while not (logs(stem)[1].is_file() and read_mcap(logs(stem)[1])["t"].size == round(CRASH_TIME / 0.01)):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.1)  # until the batch before the hang is written: the FMU is in its endless step
    for _ in range(3):
        proc.send_signal(signal.SIGINT)
        time.sleep(0.2)  # a stuck call ignores the first two
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    error = one_error_line(err, stem)
    assert error == (
        f"the run did not stop (the FMU {crashing_fmu.name} hangs?) and was killed at the stop signal 3 "
        f"after the sample at t = {CRASH_TIME:g} s"
    )
    failed_summary(stem, error)
    read_both(stem)
    checkers_pass(stem)
    assert cosim.tmp_left() == []


def test_the_crashing_copy_runs_like_the_plant_without_its_trigger(cosim, crashing_fmu):
    result = cosim.run("run", "--fmu", str(crashing_fmu), "--set", "duration=3", "--no-logs", "--json")
    assert result.returncode == 0, result.stderr
    assert cosim.tmp_left() == []


def test_a_crash_in_a_sweep_is_a_failed_row_and_the_sweep_goes_on(cosim, tmp_path, crashing_fmu):
    out = tmp_path / "sweep"
    result = cosim.run(
        "sweep", "motor", "--set", f"plant.fmu={crashing_fmu}", "--set", "duration=3",
        "--vary", f"plant.parameters.mass=5,{CRASH_MASS},5.5", "--workers", "1", "--out", str(out),
    )  # fmt: skip
    assert "Traceback" not in result.stderr, result.stderr
    assert "3 runs in" in result.stdout and "3 done now" in result.stdout and "1 failed" in result.stdout
    with open(out / "results.csv") as table:
        rows = {float(row["plant.parameters.mass"]): row for row in csv.DictReader(table)}
    assert [rows[m]["status"] for m in (5.0, CRASH_MASS, 5.5)] == ["ok", "failed", "ok"]  # one worker, replaced
    assert rows[CRASH_MASS]["error"] == f"the run crashed its worker process (SIGSEGV); FMU {crashing_fmu}"
    assert cosim.tmp_left() == []


def test_sigterm_stops_a_sweep_and_its_workers_and_a_resume_finishes_it(cosim, tmp_path):
    out = tmp_path / "sweep"
    args = ("sweep", "motor", "--set", "duration=4", "--vary", "plant.parameters.mass=5:5.5:0.1", "--workers", "2")
    proc = cosim.start(*args, "--out", str(out))
    table = out / "results.csv"
    while not (table.is_file() and table.read_text().count("\n") >= 3):  # two runs done, others running
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    workers = psutil.Process(proc.pid).children()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and err.strip() == "Error: interrupted by SIGTERM", err
    psutil.wait_procs(workers, timeout=30)
    assert not any(w.is_running() for w in workers)
    assert cosim.tmp_left() == []
    kept = table.read_text().count("\n") - 1
    assert 2 <= kept < 6
    resumed = cosim.run(*args, "--out", str(out))
    assert resumed.returncode == 0, resumed.stderr
    assert f"{6 - kept} done now, {kept} already there, 0 failed" in resumed.stdout
    assert cosim.tmp_left() == []


def _variant(source, target, change):
    with zipfile.ZipFile(source) as archive:
        entries = [(name, archive.read(name)) for name in archive.namelist()]
    with zipfile.ZipFile(target, "w") as archive:
        for name, data in change(entries):
            archive.writestr(name, data)
    return target


def _without_binaries(entries):
    return [(n, d) for n, d in entries if not n.startswith("binaries/")]


def _other_identifier(entries):
    old, new = b'modelIdentifier="linear_motor"', b'modelIdentifier="motor"'
    return [(n, d.replace(old, new) if n == "modelDescription.xml" else d) for n, d in entries]


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (
            _without_binaries,
            "{name} has no binary for this platform: expected binaries/linux64/linear_motor.so, "
            "it has no binaries (sources only?)",
        ),
        (
            _other_identifier,
            "{name}: modelIdentifier 'motor' of its model description has no library binaries/linux64/motor.so; "
            "that folder holds linear_motor.so (a wrong modelIdentifier?)",
        ),
        (
            lambda entries: [*entries, ("/etc/evil.txt", b"x")],
            "{name}: zip entry '/etc/evil.txt' points outside the FMU (an absolute path or '..'); "
            "expected paths relative to the archive, such as binaries/... and resources/...",
        ),
        (
            lambda entries: [*entries, ("resources/../../evil.txt", b"x")],
            "{name}: zip entry 'resources/../../evil.txt' points outside the FMU (an absolute path or '..'); "
            "expected paths relative to the archive, such as binaries/... and resources/...",
        ),
    ],
    ids=["no-binary", "wrong-model-identifier", "absolute-entry", "dotdot-entry"],
)
def test_an_fmu_that_cannot_be_loaded_is_one_line(cosim, tmp_path, change, expected):
    if models.build._platform(2)[0] != "linux64":
        pytest.skip("the expected texts name the Linux x86_64 binary folder")
    fmu = _variant(models.ensure_fmu("linear_motor", 2), tmp_path / "variant.fmu", change)
    result = cosim.run("run", "--fmu", str(fmu), "--no-logs")
    assert result.returncode == 2, result.stderr
    assert one_error_line(result.stderr, None) == expected.format(name=fmu.name)
    assert cosim.tmp_left() == []
    assert not (tmp_path.parent / "evil.txt").exists()


def test_an_unknown_builtin_plant_is_one_line(cosim):
    result = cosim.run("run", "--set", "plant.fmu=builtin:nosuch", "--no-logs")
    assert result.returncode == 2
    assert one_error_line(result.stderr, None) == (
        "scenario 'motor': plant.fmu (from --set): unknown built-in plant 'nosuch', expected one of "
        "builtin:linear_motor, builtin:flexible_axis or an FMU path"
    )
    assert cosim.tmp_left() == []


def test_an_fmu_refusing_a_value_after_extraction_leaves_nothing_in_tmpdir(cosim, tmp_path):
    """The FMU is extracted and loaded, then refuses the parameter: the extracted folder goes too."""
    stem = tmp_path / "refused"
    result = cosim.run("run", "--set", "plant.parameters.mass=-1", "--out", str(stem))
    assert result.returncode in (1, 2), result.stderr
    error = one_error_line(result.stderr, stem)
    assert "mass" in error
    assert cosim.tmp_left() == []
