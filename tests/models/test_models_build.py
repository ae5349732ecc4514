"""The build: archive layout, sources/ that rebuild, ensure_fmu freshness, the default folder, atomic
writes, one-line BuildErrors, and building from a package folder that must stay untouched."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description

from models import build
from models.errors import BuildError

PACKAGE = Path(build.__file__).resolve().parent


def test_archives_carry_binaries_descriptions_and_sources(plant_files):
    fmus = plant_files("linear_motor").fmus
    names2 = set(zipfile.ZipFile(fmus[2]).namelist())
    names3 = set(zipfile.ZipFile(fmus[3]).namelist())
    assert fmus[2].name == "linear_motor.fmu" and fmus[3].name == "linear_motor_fmi3.fmu"
    common = {
        "modelDescription.xml",
        "sources/physics.c",
        "sources/plant.c",
        "sources/instance.c",
        "sources/cogging.csv",
        "sources/cogging_table.h",
        "sources/model_variables.h",
    }
    assert common | {"binaries/linux64/linear_motor.so", "sources/fmi2Functions.c", "sources/fmi2Functions.h"} <= names2
    assert (
        common
        | {
            "binaries/x86_64-linux/linear_motor.so",
            "sources/fmi3Functions.c",
            "sources/fmi3Unsupported.c",
            "sources/fmi3Instance.h",
            "sources/fmi3Functions.h",
            "sources/buildDescription.xml",
        }
        <= names3
    )
    assert not any("fmi3" in n for n in names2) and not any("fmi2" in n for n in names3)
    for version, glue in ((2, ["fmi2Functions.c"]), (3, ["fmi3Functions.c", "fmi3Unsupported.c"])):
        configuration = read_model_description(str(fmus[version])).buildConfigurations[0]
        assert configuration.modelIdentifier == "linear_motor"
        assert configuration.sourceFileSets[0].sourceFiles == [
            "physics.c",
            "plant.c",
            "instance.c",
            "instance_base.c",
            *glue,
        ]


def test_generated_cogging_header_holds_the_csv_values_exactly(plant_files):
    unzipped = plant_files("linear_motor").unzipped
    header = (unzipped[2] / "sources" / "cogging_table.h").read_text()
    csv = [
        line.split(",")
        for line in (PACKAGE / "linear_motor" / "cogging.csv").read_text().splitlines()
        if line and not line.startswith("#")
    ][1:]
    body_x = header.split("COGGING_X[COGGING_ROWS] = {")[1].split("};")[0]
    body_y = header.split("COGGING_Y[COGGING_ROWS] = {")[1].split("};")[0]
    assert [float(v) for v in body_x.split(",")] == [float(r[0]) for r in csv]
    assert [float(v) for v in body_y.split(",")] == [float(r[1]) for r in csv]


@pytest.mark.parametrize("version", [2, 3])
def test_sources_rebuild_into_an_fmu_that_gives_the_same_results(plant_files, tmp_path, version):
    unzipped = plant_files("linear_motor").unzipped
    """Another tool can rebuild the FMU from sources/ alone (buildDescription.xml / SourceFiles)."""
    copy = tmp_path / "fmu"
    shutil.copytree(unzipped[version], copy)
    sources = copy / "sources"
    files = read_model_description(str(copy)).buildConfigurations[0].sourceFileSets[0].sourceFiles
    library = next((copy / "binaries").rglob("*.so"))
    library.unlink()
    compiler = build.find_compiler()
    subprocess.run(
        [
            *compiler,
            "-std=c99",
            "-O2",
            "-shared",
            "-fPIC",
            "-I",
            str(sources),
            *(str(sources / f) for f in files),
            "-o",
            str(library),
            "-lm",
        ],
        check=True,
        timeout=120,
    )
    signal = np.array([(0.0, 0.8), (0.3, -0.2)], dtype=[("time", float), ("u", float)])
    rebuilt = fmpy.simulate_fmu(str(copy), stop_time=0.5, output_interval=0.01, input=signal)
    original = fmpy.simulate_fmu(str(unzipped[version]), stop_time=0.5, output_interval=0.01, input=signal)
    assert np.max(np.abs(rebuilt["position"] - original["position"])) <= 1e-15


def test_ensure_fmu_builds_when_missing_or_stale_and_reuses_otherwise(tmp_path):
    path = build.ensure_fmu("linear_motor", 2, tmp_path)
    assert path == tmp_path / "linear_motor.fmu" and zipfile.is_zipfile(path)
    stamp = path.stat().st_mtime_ns
    assert build.ensure_fmu("linear_motor", 2, tmp_path) == path
    assert path.stat().st_mtime_ns == stamp  # up to date: not rebuilt
    os.utime(path, (1_000_000, 1_000_000))  # older than every source: the content decides, not the time
    assert build.ensure_fmu("linear_motor", 2, tmp_path) == path and path.stat().st_mtime == 1_000_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["linear_motor.fmu"]  # no temporary files left


def test_an_fmu_built_from_other_sources_is_rebuilt_even_when_newer(tmp_path):
    """Another checkout sharing the cache built its (changed) plant there: ours is rebuilt, by content."""
    path = build.ensure_fmu("linear_motor", 2, tmp_path)
    with zipfile.ZipFile(path, "a") as archive:
        archive.comment = b"offset-free-eompc sources sha256 " + b"0" * 64
    os.utime(path, None)  # newer than every source
    build.ensure_fmu("linear_motor", 2, tmp_path)
    with zipfile.ZipFile(path) as archive:
        assert archive.comment.decode().endswith(build.sources_digest("linear_motor", 2))


def test_default_fmu_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("COSIM_FMU_DIR", str(tmp_path / "explicit"))
    assert build.default_fmu_dir() == tmp_path / "explicit"
    assert build.fmu_path("linear_motor", 3) == tmp_path / "explicit" / "linear_motor_fmi3.fmu"
    monkeypatch.delenv("COSIM_FMU_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert build.default_fmu_dir() == tmp_path / "xdg" / "offset-free-eompc" / "fmus"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert build.default_fmu_dir() == tmp_path / "home" / ".cache" / "offset-free-eompc" / "fmus"


def test_bad_arguments_name_the_expected_values():
    with pytest.raises(
        ValueError, match=r"plant: expected one of \('linear_motor', 'flexible_axis'\) but found 'two_mass'"
    ):
        build.build_fmu("two_mass")
    with pytest.raises(ValueError, match="fmi_version: expected one of \\(2, 3\\) but found 1"):
        build.fmu_path("linear_motor", 1)


def test_no_compiler_is_one_line_saying_what_to_install(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(BuildError) as caught:
        build.build_fmu("linear_motor", 2, tmp_path)
    message = str(caught.value)
    assert "\n" not in message
    assert "looked for $CC, cc, gcc, clang" in message and "apt-get install gcc" in message
    assert list(tmp_path.iterdir()) == []


def test_compile_error_is_one_line_with_the_compiler_error(monkeypatch, tmp_path):
    compiler = build.find_compiler()
    monkeypatch.setenv("CC", f"{compiler[0]} -include {tmp_path}/missing.h")
    with pytest.raises(BuildError) as caught:
        build.build_fmu("linear_motor", 3, tmp_path)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("compiling linear_motor (FMI 3.0) with")
    assert "missing.h" in message and "error" in message
    assert list(tmp_path.iterdir()) == []


def test_inconsistent_model_descriptions_are_a_build_error(monkeypatch, tmp_path):
    copy = tmp_path / "models"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    xml = copy / "linear_motor" / "modelDescription.fmi3.xml"
    xml.write_text(xml.read_text().replace('unit="kg" start="5"', 'unit="kg" start="6"'))
    monkeypatch.setattr(build, "_PACKAGE", copy)
    with pytest.raises(BuildError, match="model descriptions disagree on variable 'mass'"):
        build.build_fmu("linear_motor", 2, tmp_path / "out")


def test_concurrent_builds_never_leave_half_an_fmu(tmp_path):
    script = f"from models.build import build_fmu; build_fmu('linear_motor', 3, {str(tmp_path)!r})"
    children = [subprocess.Popen([sys.executable, "-c", script]) for _ in range(3)]
    assert [c.wait(timeout=120) for c in children] == [0, 0, 0]
    assert [p.name for p in tmp_path.iterdir()] == ["linear_motor_fmi3.fmu"]
    assert zipfile.ZipFile(tmp_path / "linear_motor_fmi3.fmu").testzip() is None


def test_builds_from_a_package_folder_that_it_does_not_write_to(tmp_path):
    """As after a non-editable `pip install .`: the package is elsewhere and is left untouched."""
    site = tmp_path / "site"
    shutil.copytree(PACKAGE, site / "models", ignore=shutil.ignore_patterns("__pycache__"))
    before = sorted(str(p.relative_to(site)) for p in site.rglob("*"))
    script = textwrap.dedent(f"""
        import models, sys
        assert models.__file__.startswith({str(site)!r}), models.__file__
        print(" ".join(p.name for p in models.build_all({str(tmp_path / "out")!r})))
    """)
    env = {**os.environ, "PYTHONPATH": str(site), "PYTHONDONTWRITEBYTECODE": "1", "COSIM_FMU_DIR": ""}
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert sorted(str(p.relative_to(site)) for p in site.rglob("*")) == before
    assert done.stdout.split() == [
        "linear_motor.fmu",
        "linear_motor_fmi3.fmu",
        "flexible_axis.fmu",
        "flexible_axis_fmi3.fmu",
    ]  # the linear motor first
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "flexible_axis.fmu",
        "flexible_axis_fmi3.fmu",
        "linear_motor.fmu",
        "linear_motor_fmi3.fmu",
    ]
