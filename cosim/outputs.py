"""Where the commands write, checked once before any work: a folder that cannot be created or
written to (under a plain file, on a read-only file system, in /proc) is one line `Error: ...` and
exit code 2 before a run starts, not a traceback after it.

    folder = writable_folder(Path("logs"), "--out")          # created if needed, then probed
    target = writable_file(Path("axis.model.toml"), "-o")   # its folder probed

The probe creates and removes one empty file, so that what the permission bits do not say (a
read-only mount, root on a file system that refuses it) shows too.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.errors import InputError

if TYPE_CHECKING:
    from cosim.scenario import Scenario

__all__ = ["OutputError", "writable_folder", "writable_file", "log_out", "check_run_logs"]

_REASONS = {
    errno.EROFS: "the file system is read-only",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EEXIST: "it is a file, not a folder",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.ENOENT: "it cannot be created there",
    errno.ENOSPC: "the disk is full",
}


class OutputError(InputError):
    """An output location that cannot be written (exit code 2, before any work)."""


def writable_folder(folder: Path, what: str) -> Path:
    """`folder`, created (with its parents) when missing, where a file can be written; else an
    OutputError naming `what` (the option, e.g. "--out") and the reason."""
    folder = Path(folder)
    try:
        if folder.exists() and not folder.is_dir():
            raise FileExistsError(errno.EEXIST, "File exists", str(folder))
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".cosim-write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        reason = _REASONS.get(exc.errno or 0, exc.strerror or str(exc))
        raise OutputError(
            f"{what}: folder {str(folder)!r} cannot be written: {reason}; expected a folder you can write to"
        ) from None
    return folder


def writable_file(path: Path, what: str) -> Path:
    """`path`, a file to write: not a folder, its folder writable (see `writable_folder`)."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{what}: {str(path)!r} is a folder, expected a file name")
    writable_folder(path.parent, what)
    return path


def log_out(raw: str | None) -> Path | None:
    """`--out` of a run as given: a name ending in '/' is a folder (created here, so that the logs go
    inside it), anything else a folder that exists or the stem of the log files."""
    if raw is None:
        return None
    if raw.endswith(("/", os.sep)):
        writable_folder(Path(raw), "--out")
    return Path(raw)


def check_run_logs(scenario: Scenario, kind: str | None, out: Path | None) -> None:
    """The folder the run's logs go to (`--out`, else the scenario's logs.dir) can be written."""
    from cosim.master import log_stem

    stem = log_stem(scenario, kind or scenario.controller.kind, out)
    writable_folder(stem.parent, "--out" if out is not None else "logs.dir")
