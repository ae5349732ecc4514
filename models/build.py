"""Build the plants' co-simulation FMUs (FMI 2.0 and FMI 3.0) with the system C compiler.

Each archive holds the model description, the shared library and a self-contained ``sources/``
folder (with ``buildDescription.xml`` for FMI 3.0) from which another tool can rebuild it. Nothing is
written into the package folder, so a non-editable ``pip install .`` can build too.

Example::

    from models import ensure_fmu
    path = ensure_fmu("linear_motor", fmi_version=3)   # builds once, then reuses the file
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import shlex
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

from models import codegen
from models.errors import BuildError

PLANTS: tuple[str, ...] = ("linear_motor", "flexible_axis")
"""Names of the plants that can be built, each a folder of ``models/``."""

FMI_VERSIONS: tuple[int, ...] = (2, 3)

_PACKAGE = Path(__file__).resolve().parent
_SHARED = _PACKAGE / "src"
_HEADERS = _PACKAGE / "include"
GLUE_SOURCES = {
    2: ("instance_base.c", "fmi2Functions.c"),
    3: ("instance_base.c", "fmi3Functions.c", "fmi3Unsupported.c"),
}
"""The FMI glue of each version, shared by the plants and the controller FMU: it calls an implementation of
``instance.h`` (``instance.c`` over ``model.h`` for the plants), which ``instance_base.c`` helps."""
GLUE_HEADERS = {2: ("instance.h", "instance_base.h"), 3: ("instance.h", "instance_base.h", "fmi3Instance.h")}
_SHARED_SOURCES = {v: ("instance.c", *GLUE_SOURCES[v]) for v in GLUE_SOURCES}
_SHARED_HEADERS = {v: ("model.h", "plant_instance.h", *GLUE_HEADERS[v]) for v in GLUE_HEADERS}
SHARED_GLUE_DIR = _SHARED
"""The folder of the FMI glue (``GLUE_SOURCES``, ``GLUE_HEADERS``) and of the plants' ``instance.c``."""
FMI_HEADERS_DIR = _HEADERS
"""The FMI 2.0 and 3.0 headers, one folder each: ``fmi2/``, ``fmi3/``."""
_CFLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-Wall", "-Wextra")
CFLAGS = _CFLAGS
"""The C compiler flags of every FMU build."""
_COMPILERS = ("cc", "gcc", "clang")


def default_fmu_dir() -> Path:
    """$COSIM_FMU_DIR, else $XDG_CACHE_HOME/offset-free-eompc/fmus, else ~/.cache/offset-free-eompc/fmus."""
    if os.environ.get("COSIM_FMU_DIR"):
        return Path(os.environ["COSIM_FMU_DIR"]).expanduser()
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache).expanduser() / "offset-free-eompc" / "fmus"


def fmu_path(plant: str = "linear_motor", fmi_version: int = 2, out_dir: Path | None = None) -> Path:
    """Where the FMU of `plant` lives: ``<plant>.fmu`` (FMI 2.0) or ``<plant>_fmi3.fmu`` (FMI 3.0)."""
    _check_arguments(plant, fmi_version)
    name = f"{plant}.fmu" if fmi_version == 2 else f"{plant}_fmi{fmi_version}.fmu"
    return Path(out_dir if out_dir is not None else default_fmu_dir()) / name


def source_files(plant: str = "linear_motor", fmi_version: int = 2) -> list[Path]:
    """Every file the FMU is built from (an FMU older than any of them is rebuilt)."""
    _check_arguments(plant, fmi_version)
    plant_dir = _PACKAGE / plant
    files = [
        p
        for p in sorted(plant_dir.iterdir())
        if p.suffix in (".c", ".h", ".csv") or p.name.endswith(f".fmi{fmi_version}.xml")
    ]
    shared = [*_SHARED_SOURCES[fmi_version], *_SHARED_HEADERS[fmi_version]]
    files += [_SHARED / name for name in shared] + sorted((_HEADERS / f"fmi{fmi_version}").glob("*.h"))
    return files + [_PACKAGE / "build.py", _PACKAGE / "codegen.py"]


_DIGEST_PREFIX = "offset-free-eompc sources sha256 "
"""The archive comment of a built-in plant's FMU, followed by :func:`sources_digest`."""


def sources_digest(plant: str = "linear_motor", fmi_version: int = 2) -> str:
    """SHA-256 of the names and contents of :func:`source_files`: what the FMU was built from."""
    digest = hashlib.sha256()
    for path in source_files(plant, fmi_version):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _built_from(target: Path) -> str | None:
    """The sources digest in the archive's comment, or None (not one of ours, or unreadable)."""
    try:
        with zipfile.ZipFile(target) as archive:
            comment = archive.comment.decode(errors="replace")
    except (OSError, zipfile.BadZipFile):
        return None
    return comment[len(_DIGEST_PREFIX) :] if comment.startswith(_DIGEST_PREFIX) else None


def ensure_fmu(
    plant: str = "linear_motor",
    fmi_version: int = 2,
    out_dir: Path | None = None,
    announce: Callable[[str], object] | None = None,
) -> Path:
    """Return the FMU, building it first when it is missing or was built from other sources (the
    digest of its sources is the archive's comment: by content, not by time, so that two checkouts
    sharing the cache folder never run each other's plant); `announce` gets a line before a build
    (``Building linear_motor.fmu (first run) ...``)."""
    target = fmu_path(plant, fmi_version, out_dir)
    why = "first run"
    if target.is_file():
        if _built_from(target) == sources_digest(plant, fmi_version):
            return target
        why = "its sources changed"
    if announce is not None:
        announce(f"Building {target.name} ({why}) into {target.parent} ...")
    return build_fmu(plant, fmi_version, out_dir)


def build_all(out_dir: Path | None = None) -> list[Path]:
    """Build every plant for every FMI version; return the FMU paths."""
    return [build_fmu(plant, version, out_dir) for plant in PLANTS for version in FMI_VERSIONS]


def build_fmu(plant: str = "linear_motor", fmi_version: int = 2, out_dir: Path | None = None) -> Path:
    """Compile `plant` into an FMI `fmi_version` co-simulation FMU and return its path.

    The archive is written to a temporary file next to the target and renamed, so that no process
    ever sees half an FMU. Raises BuildError (one line) when there is no C compiler or the sources
    do not compile.
    """
    target = fmu_path(plant, fmi_version, out_dir)
    compiler = find_compiler()
    platform_dir, suffix = platform_folder(fmi_version)
    description = _description(plant, fmi_version)
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"{plant}_fmi{fmi_version}_") as work:
        root = Path(work)
        sources = root / "sources"
        c_files = _stage_sources(plant, description, sources)
        library = root / "binaries" / platform_dir / f"{description.model_identifier}{suffix}"
        library.parent.mkdir(parents=True)
        compile_library(compiler, sources, c_files, library, f"{plant} (FMI {fmi_version}.0)")
        model_description = (_PACKAGE / plant / f"modelDescription.fmi{fmi_version}.xml").read_text()
        if fmi_version == 2:
            model_description = with_source_files(model_description, c_files)
        else:
            (sources / "buildDescription.xml").write_text(build_description(description.model_identifier, c_files))
        (root / "modelDescription.xml").write_text(model_description)
        zip_atomically(root, target, _DIGEST_PREFIX + sources_digest(plant, fmi_version))
    return target


def find_compiler() -> list[str]:
    """The C compiler command: $CC if set, else the first of cc, gcc, clang on PATH."""
    candidates = []
    if os.environ.get("CC"):
        candidates.append(shlex.split(os.environ["CC"]))
    candidates += [[name] for name in _COMPILERS]
    for command in candidates:
        if command and shutil.which(command[0]):
            return command
    raise BuildError(
        "no C compiler found (looked for $CC, cc, gcc, clang): install one, e.g. 'apt-get install gcc'"
        " (Debian/Ubuntu) or 'xcode-select --install' (macOS), or set CC"
    )


def _stage_sources(plant: str, description: codegen.Description, dest: Path) -> list[str]:
    """Copy the plant, the shared FMI glue and the FMI headers into `dest` (one flat folder) and write
    the generated headers there; return the names of the C files to compile."""
    fmi_version = description.fmi_version
    dest.mkdir(parents=True, exist_ok=True)
    plant_dir = _PACKAGE / plant
    for path in source_files(plant, fmi_version):
        if path.suffix in (".c", ".h", ".csv"):
            shutil.copy2(path, dest / path.name)
    (dest / "model_variables.h").write_text(
        codegen.variables_header(description, f"{plant}/modelDescription.fmi{fmi_version}.xml")
    )
    for table in sorted(plant_dir.glob("*.csv")):
        positions, values = codegen.read_table(table)
        header = codegen.table_header(positions, values, table.stem.upper(), f"{plant}/{table.name}")
        (dest / f"{table.stem}_table.h").write_text(header)
    plant_c = sorted(p.name for p in plant_dir.glob("*.c"))
    return plant_c + list(_SHARED_SOURCES[fmi_version])


def _check_arguments(plant: str, fmi_version: int) -> None:
    if plant not in PLANTS:
        raise ValueError(f"plant: expected one of {PLANTS} but found {plant!r}")
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version: expected one of {FMI_VERSIONS} but found {fmi_version!r}")


def platform_folder(fmi_version: int) -> tuple[str, str]:
    """The binaries/ folder of this platform for `fmi_version` and the shared library's suffix."""
    system, machine = platform.system(), platform.machine().lower()
    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if system == "Linux" and machine == "x86_64":
        return ("linux64" if fmi_version == 2 else "x86_64-linux"), ".so"
    if system == "Linux" and machine == "aarch64" and fmi_version == 3:
        return "aarch64-linux", ".so"
    if system == "Darwin":
        return ("darwin64" if fmi_version == 2 else f"{machine}-darwin"), ".dylib"
    raise BuildError(
        f"building FMI {fmi_version}.0 binaries on {system} {machine} is not supported (Linux x86_64 or macOS)"
    )


def _description(plant: str, fmi_version: int) -> codegen.Description:
    """The model description of `fmi_version`, checked against the other versions' descriptions."""
    descriptions = {
        v: codegen.read_description(_PACKAGE / plant / f"modelDescription.fmi{v}.xml") for v in FMI_VERSIONS
    }
    for version, description in descriptions.items():
        if description.fmi_version != version:
            raise BuildError(
                f"{plant}/modelDescription.fmi{version}.xml: "
                f"fmiVersion expected {version}.0 but found {description.fmi_version}"
            )
    first, *others = descriptions.values()
    for other in others:
        codegen.compare_descriptions(first, other)
    return descriptions[fmi_version]


def compile_library(
    compiler: list[str],
    sources: Path,
    c_files: list[str],
    library: Path,
    what: str,
    include_dirs: tuple[str, ...] = (".",),
    objects: Sequence[Path] = (),
) -> None:
    """Compile `c_files` (relative to `sources`) and link `objects` (compiled already) into the shared
    `library`; BuildError (one line, the compiler's first errors) when they do not compile.
    `include_dirs` are relative to `sources`."""
    command = [
        *compiler,
        *_CFLAGS,
        "-shared",
        *(flag for d in include_dirs for flag in ("-I", str(sources / d))),
        *(str(sources / f) for f in c_files),
        *(str(o) for o in objects),
        "-o",
        str(library),
        "-lm",
    ]
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    except OSError as error:
        raise BuildError(f"compiling {what} failed: cannot run {compiler[0]}: {error}") from None
    if result.returncode != 0:
        lines = [line.strip() for line in result.stderr.splitlines() if line.strip()]
        errors = (
            [line for line in lines if "error" in line.lower()] or lines[-3:] or [f"exit status {result.returncode}"]
        )
        raise BuildError(f"compiling {what} with {compiler[0]} failed: " + " | ".join(errors[:3]))


def with_source_files(xml: str, c_files: list[str]) -> str:
    """Insert the FMI 2.0 <SourceFiles> list into the CoSimulation element."""
    files = "".join(f'\n      <File name="{name}"/>' for name in c_files)
    replacement = f"\\1>\n    <SourceFiles>{files}\n    </SourceFiles>\n  </CoSimulation>"
    xml, count = re.subn(r"(<CoSimulation\b[^>]*?)\s*/>", replacement, xml, count=1)
    if count != 1:
        raise BuildError(
            "modelDescription.fmi2.xml: expected an empty <CoSimulation .../> element to add SourceFiles to"
        )
    return xml


def build_description(model_identifier: str, c_files: list[str], include_dirs: tuple[str, ...] = (".",)) -> str:
    """The FMI 3.0 sources/buildDescription.xml: the C files and include folders (relative to sources/)."""
    files = "".join(f'\n      <SourceFile name="{name}"/>' for name in c_files)
    folders = "".join(f'\n      <IncludeDirectory name="{name}"/>' for name in include_dirs)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiBuildDescription fmiVersion="3.0">\n'
        f'  <BuildConfiguration modelIdentifier="{model_identifier}">\n'
        f'    <SourceFileSet language="C99">{files}{folders}\n'
        "    </SourceFileSet>\n"
        '    <Library name="m" external="true" description="C math library"/>\n'
        "  </BuildConfiguration>\n"
        "</fmiBuildDescription>\n"
    )


def zip_atomically(root: Path, target: Path, comment: str = "") -> None:
    """Zip the folder `root` into `target` through a temporary file renamed over it; ``comment``
    becomes the archive's comment (the built-in plants: the digest of their sources)."""
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(handle)
    try:
        with zipfile.ZipFile(temporary, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.comment = comment.encode()
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    archive.write(path, path.relative_to(root).as_posix())
        os.chmod(temporary, 0o644)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


_platform = platform_folder  # the name the tests knew
