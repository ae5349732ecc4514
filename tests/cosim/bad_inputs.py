"""What the bad-input tests share: the real CLI in-process (click's runner), a private TMPDIR and
working directory per test, and the one-line error check."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from click.testing import CliRunner, Result

from cosim.cli import cli


@pytest.fixture(name="private_tmp")
def private_tmp_fixture(tmp_path, monkeypatch):
    """A private, empty TMPDIR and working directory; the test fails if anything is left in TMPDIR."""
    tmp, work = tmp_path / "tmp", tmp_path / "work"
    tmp.mkdir()
    work.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.chdir(work)
    yield work
    assert sorted(p.name for p in tmp.iterdir()) == []


def cosim(*args: str) -> Result:
    """`cosim ARGS` through the real command group (its error handling included)."""
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def assert_error(result: Result, message: str, code: int = 2) -> None:
    """Exactly one line `Error: message` on stderr, nothing on stdout, exit `code`, no traceback."""
    assert result.stderr == f"Error: {message}\n", result.output
    assert result.exit_code == code
    assert result.stdout == ""
    assert "Traceback" not in result.output


def files_under(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))
