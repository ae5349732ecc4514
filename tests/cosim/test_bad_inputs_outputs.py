"""Outputs that cannot be written, through the real CLI: one line `Error: ...`, exit 2, before any
work (no FMU extracted: nothing in TMPDIR); and `--out newdir/` writing inside a new folder."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from bad_inputs import assert_error, cosim, files_under, private_tmp_fixture  # noqa: F401  # the fixture private_tmp

pytestmark = pytest.mark.usefixtures("private_tmp")

CANNOT = "cannot be written"
EXPECTED = "expected a folder you can write to"


@pytest.fixture(scope="module")
def fmu() -> Path:
    import models

    return models.ensure_fmu("linear_motor", 2)


def commands(out: str, fmu: Path) -> dict[str, list[str]]:
    """Every command that writes, with its output option set to `out` (a folder, or a file in it)."""
    return {
        "run": ["run", "--out", f"{out}/run"],
        "run-folder": ["run", "--out", f"{out}/"],
        "logs.dir": ["run", "--set", f"logs.dir={out}/logs"],
        "compare": ["compare", "--out", f"{out}/cmp"],
        "compare-logs.dir": ["compare", "--set", f"logs.dir={out}/logs"],
        "sweep": ["sweep", "motor", "--vary", "noise.std=0,1e-6", "--out", f"{out}/sweep"],
        "build": ["build", "--out", f"{out}/fmus"],
        "identify": ["identify", str(fmu), "--input", "u", "--output", "position", "-o", f"{out}/m.toml"],
    }


OPTION = {"logs.dir": "logs.dir", "compare-logs.dir": "logs.dir", "identify": "-o"}
FOLDER = {
    "run": "",
    "run-folder": "",
    "logs.dir": "/logs",
    "compare": "/cmp",
    "compare-logs.dir": "/logs",
    "sweep": "/sweep",
    "build": "/fmus",
    "identify": "",
}


def test_an_output_under_a_plain_file(private_tmp, fmu):
    (private_tmp / "plain").write_text("not a folder\n")
    for name, args in commands("plain", fmu).items():
        folder = "plain" + FOLDER[name]
        reason = "it is a file, not a folder" if folder == "plain" else "a part of the path is a file, not a folder"
        assert_error(cosim(*args), f"{OPTION.get(name, '--out')}: folder {folder!r} {CANNOT}: {reason}; {EXPECTED}")
    assert files_under(private_tmp) == ["plain"]


def test_an_output_in_proc(fmu):
    for name, args in commands("/proc/cosim-test", fmu).items():
        folder = "/proc/cosim-test" + FOLDER[name]
        message = f"{OPTION.get(name, '--out')}: folder {folder!r} {CANNOT}: it cannot be created there; {EXPECTED}"
        assert_error(cosim(*args), message)


@pytest.fixture
def read_only(tmp_path):
    """A read-only file system (a tmpfs mounted ro): CI runs as root; skipped where mounting is refused."""
    folder = tmp_path / "ro"
    folder.mkdir()
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("mounting a read-only tmpfs needs root and mount(8)")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(folder)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"mount is not permitted here: {done.stderr.decode().strip()}")
    yield folder
    subprocess.run(["umount", str(folder)], check=True)


def test_an_output_on_a_read_only_file_system(read_only, fmu):
    for name, args in commands(str(read_only), fmu).items():
        folder = str(read_only) + FOLDER[name]
        reason = "the file system is read-only"
        assert_error(cosim(*args), f"{OPTION.get(name, '--out')}: folder {folder!r} {CANNOT}: {reason}; {EXPECTED}")
    assert files_under(read_only) == []


def test_a_model_file_that_is_a_folder(private_tmp, fmu):
    (private_tmp / "m.toml").mkdir()
    args = ["identify", str(fmu), "--input", "u", "--output", "position", "-o", "m.toml"]
    assert_error(cosim(*args), "-o: 'm.toml' is a folder, expected a file name")


def test_the_real_console_script_gives_the_same_line(private_tmp):
    """The installed `cosim` command, in a process of its own (its TMPDIR private too)."""
    (private_tmp / "plain").write_text("")
    done = subprocess.run(
        [sys.executable, "-m", "cosim", "run", "--out", "plain/x"], capture_output=True, text=True, timeout=120
    )
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == f"Error: --out: folder 'plain' {CANNOT}: it is a file, not a folder; {EXPECTED}\n"


def test_out_naming_a_new_folder_writes_inside_it(private_tmp):
    result = cosim("run", "--set", "duration=0.2", "--out", "newdir/", "--json")
    assert result.exit_code == 0, result.output
    logs = json.loads(result.stdout)["logs"]
    assert sorted(Path(p).parent for p in logs.values()) == [Path("newdir")] * 3
    assert sorted(p.suffix for p in (private_tmp / "newdir").iterdir()) == [".json", ".mcap", ".rrd"]
    assert not list(private_tmp.glob("newdir.*"))
    # without the slash, a name that is no folder is the stem of the files (as before)
    result = cosim("run", "--set", "duration=0.2", "--out", "trial1", "--json")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in private_tmp.glob("trial1*")) == ["trial1.json", "trial1.mcap", "trial1.rrd"]
