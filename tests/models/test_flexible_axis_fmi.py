"""The flexible axis's FMUs as documented: the archive holds the plant and the shared glue, the variables
have the documented value references, units and defaults (the FMI behaviour of every plant: test_fmi.py)."""

from __future__ import annotations

import zipfile

import pytest
from flexible_axis_harness import DEFAULTS, OUTPUTS, VERSIONS
from fmpy import read_model_description

VALUE_REFERENCES = {
    "time": 0,
    "motor_current": 1,
    "load_position": 10,
    "load_velocity": 11,
    "motor_position": 12,
    "motor_velocity": 13,
    "friction_current": 14,
    "stuck": 15,
    "motor_mass": 20,
    "load_mass": 21,
    "stiffness": 22,
    "coupling_damping": 23,
    "motor_damping": 24,
    "load_damping": 25,
    "force_constant": 26,
    "coulomb_current": 27,
    "static_current": 28,
    "friction": 29,
    "initial_position": 30,
    "internal_step": 31,
}
"""As documented in models/flexible_axis/README.md."""


@pytest.mark.parametrize("version", VERSIONS)
def test_archive_holds_the_plant_and_the_shared_glue(plant_files, version):
    fmu = plant_files("flexible_axis").fmus[version]
    assert fmu.name == ("flexible_axis.fmu" if version == 2 else "flexible_axis_fmi3.fmu")
    names = set(zipfile.ZipFile(fmu).namelist())
    platform = "linux64" if version == 2 else "x86_64-linux"
    assert {
        "modelDescription.xml",
        f"binaries/{platform}/flexible_axis.so",
        "sources/physics.c",
        "sources/plant.c",
        "sources/instance.c",
        "sources/model_variables.h",
        f"sources/fmi{version}Functions.c",
    } <= names
    assert not any(n.endswith(".csv") or "cogging" in n for n in names)  # nothing of the linear motor
    configuration = read_model_description(str(fmu)).buildConfigurations[0]
    assert configuration.modelIdentifier == "flexible_axis"
    glue = (
        ["instance_base.c", "fmi2Functions.c"]
        if version == 2
        else ["instance_base.c", "fmi3Functions.c", "fmi3Unsupported.c"]
    )
    assert configuration.sourceFileSets[0].sourceFiles == ["physics.c", "plant.c", "instance.c", *glue]


@pytest.mark.parametrize("version", VERSIONS)
def test_variables_value_references_units_and_defaults_are_the_documented_ones(plant_files, version):
    variables = {v.name: v for v in plant_files("flexible_axis").descriptions[version].modelVariables}
    assert {name: v.valueReference for name, v in variables.items()} == VALUE_REFERENCES
    for name, value in DEFAULTS.items():
        assert float(variables[name].start) == value, name
    units = {name: v.unit for name, v in variables.items() if v.unit}
    assert units["motor_current"] == "A" and units["load_position"] == "m" and units["stiffness"] == "N/m"
    assert variables["motor_current"].causality == "input"
    assert [n for n, v in variables.items() if v.causality == "output"] == list(OUTPUTS)
    assert variables["friction"].type == "Enumeration" and int(variables["friction"].start) == 1
