"""The FMU archive checked before it is extracted and loaded: entries that would land outside the
extraction folder, and the binary this platform needs, each refused with one line naming what is wrong
and what was expected (fmpy raises plain Exceptions, or silently rewrites such entries)."""

from __future__ import annotations

import contextlib
import shutil
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any

from fmpy import read_model_description

from cosim.errors import InputError


class FmuFileError(InputError):
    """The file is not a usable co-simulation FMU, or its variables do not fit the mapping."""


def describe(path: Path) -> Any:
    """The model description of an FMU file, or a one-line FmuFileError saying what is wrong."""
    path = Path(path)
    if not path.exists():
        raise FmuFileError(f"FMU {str(path)!r} does not exist")
    if path.is_dir():
        raise FmuFileError(f"FMU {str(path)!r} is a folder, expected an .fmu file")
    try:
        return read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises plain Exceptions, zipfile and lxml their own
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FmuFileError(f"{str(path)!r} is not an FMU: {reason}") from None


def binary_entry(md: Any) -> str:
    """The archive entry of the shared library this platform loads for `md`'s co-simulation."""
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    folder = platform if md.fmiVersion.startswith("2") else platform_tuple
    return f"binaries/{folder}/{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"


def check_archive(path: Path, md: Any) -> None:
    """Refuse entries with an absolute path or `..`, and an archive without this platform's binary."""
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
    except (OSError, zipfile.BadZipFile) as exc:
        raise FmuFileError(f"{path.name}: not a readable zip archive: {exc}") from None
    _check_entries(path, names)
    _check_binary(path, md, names)


def _check_entries(path: Path, names: list[str]) -> None:
    for name in names:
        parts = PurePosixPath(name.replace("\\", "/")).parts
        if name.startswith(("/", "\\")) or (parts and ":" in parts[0]) or ".." in parts:
            raise FmuFileError(
                f"{path.name}: zip entry {name!r} points outside the FMU (an absolute path or '..'); "
                "expected paths relative to the archive, such as binaries/... and resources/..."
            )


def _check_binary(path: Path, md: Any, names: list[str]) -> None:
    wanted = binary_entry(md)
    if wanted in names:
        return
    folder = wanted.rsplit("/", 1)[0] + "/"
    here = sorted(n.removeprefix(folder) for n in names if n.startswith(folder) and n != folder)
    if here:
        raise FmuFileError(
            f"{path.name}: modelIdentifier {md.coSimulation.modelIdentifier!r} of its model description has no "
            f"library {wanted}; that folder holds {', '.join(here)} (a wrong modelIdentifier?)"
        )
    platforms = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
    has = f"binaries for {', '.join(platforms)} only" if platforms else "no binaries (sources only?)"
    raise FmuFileError(f"{path.name} has no binary for this platform: expected {wanted}, it has {has}")


def extract(path: Path, folder: str) -> None:
    """Extract the FMU into `folder`; an error of fmpy or zipfile as one line."""
    from fmpy import extract as fmpy_extract

    try:
        fmpy_extract(str(path), unzipdir=folder)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions, zipfile and the OS their own
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FmuFileError(f"{path.name}: cannot extract the FMU: {reason}") from None


def release(fmu: Any, initialised: bool, folder: str | Path) -> None:
    """Terminate (when initialised) and free an fmpy FMU instance, then remove its extracted folder;
    `fmu` None (already released) only removes the folder."""
    try:
        if fmu is not None and getattr(fmu, "component", None):
            if initialised:
                # the instance may already be in an error state; freeing is what matters
                with contextlib.suppress(Exception):
                    fmu.terminate()
            fmu.freeInstance()  # also unloads the library
        elif fmu is not None:
            fmu.freeLibrary()  # instantiation failed: no instance, but the library is loaded
    finally:
        shutil.rmtree(folder, ignore_errors=True)
