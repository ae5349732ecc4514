"""The exported system (cosim.export.ssp) and its run in libcosim (cosim.export.libcosim_run).

The SSD is checked against the normative SSP 1.0 schema that fmpy ships, and for the elements
libcosim reads. The pair runs in libcosim (libcosimpy) with the plant FMU and a controller FMU: the
project's Python controller built as a pythonfmu FMU with the controller FMU's interface and timing
contract (ssp_controller.py). libcosim's fixed-step algorithm is Jacobi, so the plant receives u_k
one sample late; its positions are compared, per sample, with `cosim run`'s loop (the master, the
real plant FMU, the real controller) whose controller's current is applied one sample late, and the
zero-delay `cosim run` is shown to differ. The scenario's measurement noise is in the system too.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import controller as ctl
import models
from cosim import master
from cosim import scenario as sc
from cosim.errors import InputError
from cosim.export import ssp as ssp_mod
from cosim.export.libcosim_run import LibcosimError, LibcosimMissing, LibcosimRun, run_ssp
from cosim.export.ssp import NS, SspError, move_events, write_ssp

HERE = Path(__file__).parent
POSITION_TOL = 1e-9  # m
CURRENT_TOL = 1e-9  # A
# With noise the controller measures (y_k + n_0) + (n_k - n_0), not y_k + n_k: a rounding at the
# ulp of y (1e-17 m) that motor's stick-slip loop grows to 1e-12 m and 1.6e-9 A (measured).
CURRENT_TOL_NOISE = 1e-8  # A
NOISELESS = ("noise.std=0",)
UNADAPTED = ("controller.adaptation=false",)
NO_HOLD = ("settle_before=0",)  # write_ssp refuses the servo hold before t = 0 (test_start_hold.py)


def _libcosimpy() -> None:
    pytest.importorskip("libcosimpy", reason="libcosimpy is not installed (pip install libcosimpy==0.0.6)")


def build_python_controller(out: Path, scenario: str, overrides: tuple[str, ...] = (), kind: str | None = None) -> Path:
    """ssp_controller.py with its controller.json, built by pythonfmu (offline) into out/."""
    out.mkdir(parents=True, exist_ok=True)
    config = out / "controller.json"
    config.write_text(json.dumps({"scenario": scenario, "overrides": list(overrides), "kind": kind}))
    cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(HERE / "ssp_controller.py"), str(config)]
    subprocess.run([*cmd, "-d", str(out)], check=True, capture_output=True, text=True)
    return out / "PythonController.fmu"


@pytest.fixture(scope="module")
def plant_fmu() -> Path:
    return models.ensure_fmu("linear_motor", 2)


@pytest.fixture(scope="module")
def paper_controller(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_python_controller(tmp_path_factory.mktemp("paper"), "paper")  # noise is not the controller's


def _ssd(path: Path) -> Any:
    from lxml import etree

    return etree.fromstring(zipfile.ZipFile(path).read(ssp_mod.SSD_ENTRY))


@pytest.fixture(scope="module")
def paper_ssp(plant_fmu: Path, paper_controller: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    scenario = sc.load("paper", [*NO_HOLD, *NOISELESS])
    return write_ssp(plant_fmu, paper_controller, scenario, tmp_path_factory.mktemp("ssp") / "paper.ssp")


# --- the archive and its SSD -------------------------------------------------------------------


def test_the_ssd_validates_against_the_ssp_1_0_schema(paper_ssp: Path) -> None:
    from fmpy.ssp import ssd as fmpy_ssd
    from lxml import etree

    schema = etree.XMLSchema(file=str(Path(fmpy_ssd.__file__).parent / "schema" / "SystemStructureDescription.xsd"))
    assert schema.validate(_ssd(paper_ssp)), [str(e) for e in schema.error_log]


def test_the_archive_holds_the_ssd_both_fmus_and_the_moves(paper_ssp: Path) -> None:
    names = set(zipfile.ZipFile(paper_ssp).namelist())
    assert names == {ssp_mod.SSD_ENTRY, ssp_mod.PLANT_ENTRY, ssp_mod.CONTROLLER_ENTRY, ssp_mod.SCENARIO_ENTRY}


def test_the_ssd_has_what_libcosim_reads(paper_ssp: Path) -> None:
    root = _ssd(paper_ssp)
    experiment = root.find("ssd:DefaultExperiment", NS)
    assert (float(experiment.get("startTime")), float(experiment.get("stopTime"))) == (0.0, 2.5)
    fixed = experiment.find("ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert float(fixed.get("baseStepSize")) == 0.01
    components = {c.get("name"): c for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)}
    assert {name: c.get("source") for name, c in components.items()} == {
        "plant": "resources/plant.fmu",
        "controller": "resources/controller.fmu",
    }
    for c in components.values():
        assert float(c.find("ssd:Annotations/ssc:Annotation/osp:StepSizeHint", NS).get("value")) == 0.01
    connections = {
        (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS)
    }
    assert connections == {
        ("plant", "position", "controller", "position_measured"),
        ("controller", "current", "plant", "u"),
    }
    plant_params = components["plant"].findall(".//ssv:Parameter", NS)
    assert [(p.get("name"), p[0].tag.split("}")[1], p[0].get("value")) for p in plant_params] == [
        ("friction_model", "Integer", "2")  # "paper", by its item value
    ]


def test_the_moves_are_a_libcosim_scenario_half_a_sample_before_their_sample(paper_ssp: Path) -> None:
    doc = json.loads(zipfile.ZipFile(paper_ssp).read(ssp_mod.SCENARIO_ENTRY))
    assert doc["defaults"] == {"model": "controller", "action": "override"}
    assert [(e["variable"], e["value"]) for e in doc["events"]] == [
        ("target", 0.2),
        ("motion_time", pytest.approx(0.6, abs=1e-15)),  # K* = 60 samples
        ("move_request", 1),
    ]
    assert [e["time"] for e in doc["events"]] == [pytest.approx(0.395, abs=1e-15)] * 3
    assert doc["end"] == pytest.approx(2.5, abs=1e-15)


def test_the_measurement_noise_is_an_offset_then_biases(
    plant_fmu: Path, paper_controller: Path, tmp_path: Path
) -> None:
    scenario = sc.load("paper", list(NO_HOLD))
    ssp = write_ssp(plant_fmu, paper_controller, scenario, tmp_path / "noisy.ssp")
    noise = master.prepare(scenario, logs=[]).noise  # what cosim run adds
    link = _ssd(ssp).find("ssd:System/ssd:Connections/ssd:Connection[@endConnector='position_measured']", NS)
    transformation = link.find("ssc:LinearTransformation", NS)
    assert (float(transformation.get("factor")), float(transformation.get("offset"))) == (1.0, noise[0])
    events = json.loads(zipfile.ZipFile(ssp).read(ssp_mod.SCENARIO_ENTRY))["events"]
    biases = [e for e in events if e["variable"] == "position_measured"]
    assert [e["action"] for e in biases] == ["bias"] * 249
    assert [e["value"] for e in biases] == [float(n - noise[0]) for n in noise[1:]]
    assert [e["time"] for e in biases] == pytest.approx([(k - 0.5) * 0.01 for k in range(1, 250)], abs=1e-15)
    assert [e["variable"] for e in events if e["time"] == biases[39]["time"]] == [
        "position_measured",
        "target",
        "motion_time",
        "move_request",
    ]


def test_the_noisy_ssd_validates_against_the_ssp_1_0_schema(
    plant_fmu: Path, paper_controller: Path, tmp_path: Path
) -> None:
    from fmpy.ssp import ssd as fmpy_ssd
    from lxml import etree

    ssp = write_ssp(plant_fmu, paper_controller, sc.load("paper", list(NO_HOLD)), tmp_path / "noisy.ssp")
    schema = etree.XMLSchema(file=str(Path(fmpy_ssd.__file__).parent / "schema" / "SystemStructureDescription.xsd"))
    assert schema.validate(_ssd(ssp)), [str(e) for e in schema.error_log]


def _by_name(fmu: Path) -> dict[str, Any]:
    return {v.name: v for v in read_model_description(str(fmu)).modelVariables}


def test_the_packaged_plant_declares_its_enumeration_as_an_integer(
    paper_ssp: Path, plant_fmu: Path, tmp_path: Path
) -> None:
    packaged = tmp_path / "plant.fmu"
    packaged.write_bytes(zipfile.ZipFile(paper_ssp).read(ssp_mod.PLANT_ENTRY))
    assert validate_fmu(str(packaged)) == []
    new, old = _by_name(packaged), _by_name(plant_fmu)
    assert (new["friction_model"].type, old["friction_model"].type) == ("Integer", "Enumeration")
    assert new["friction_model"].valueReference == old["friction_model"].valueReference
    assert str(new["friction_model"].start) == str(old["friction_model"].start) == "1"
    others = sorted(set(old) - {"friction_model"})
    assert [(new[n].type, new[n].valueReference) for n in others] == [
        (old[n].type, old[n].valueReference) for n in others
    ]
    with zipfile.ZipFile(packaged) as new_zip, zipfile.ZipFile(plant_fmu) as old_zip:
        binaries = [n for n in old_zip.namelist() if n.startswith("binaries/")]
        assert binaries
        assert [new_zip.read(n) for n in binaries] == [old_zip.read(n) for n in binaries]


def test_enumerations_as_integers_changes_only_the_named_variables() -> None:
    text = (
        '<a><ScalarVariable name="m" valueReference="3"><Enumeration declaredType="T" start="2"/></ScalarVariable>'
        '<ScalarVariable name="n" valueReference="4"><Enumeration declaredType="T" start="1"/></ScalarVariable></a>'
    )
    assert ssp_mod.enumerations_as_integers(text, ["m"]) == (
        '<a><ScalarVariable name="m" valueReference="3"><Integer start="2"/></ScalarVariable>'
        '<ScalarVariable name="n" valueReference="4"><Enumeration declaredType="T" start="1"/></ScalarVariable></a>'
    )


# --- the move schedule -------------------------------------------------------------------------


def test_move_events_follow_reference_at() -> None:
    moves = (ctl.Move(0.0, 0.1, 0.3), ctl.Move(0.405, 0.2, 0.6), ctl.Move(2.0, 0.0, 0.0))
    events = move_events(moves, 0.01, 250)
    assert [(e.k, e.target, e.request) for e in events] == [(0, 0.1, 1), (41, 0.2, 2), (200, 0.0, 3)]
    # K* at the sample the move is taken, as reference_at gives it (0.405 + 0.6 - 0.41 s: 59.4999.. -> 59)
    assert [round(e.motion_time / 0.01) for e in events] == [30, 59, 0]
    for e in events:
        assert ctl.reference_at(moves, e.k * 0.01, 0.01, [0.0]).k_star == round(e.motion_time / 0.01)


def test_a_move_at_t0_is_given_as_start_values(plant_fmu: Path, paper_controller: Path, tmp_path: Path) -> None:
    scenario = sc.load("paper", [*NO_HOLD, *NOISELESS, "moves=[{time=0.0, target=0.1, motion_time=0.5}]"])
    root = _ssd(write_ssp(plant_fmu, paper_controller, scenario, tmp_path / "t0.ssp"))
    params = root.findall("ssd:System/ssd:Elements/ssd:Component[@name='controller']//ssv:Parameter", NS)
    assert {p.get("name"): float(p[0].get("value")) for p in params} == {
        "sample_offset": 0.0,
        "target": 0.1,
        "motion_time": 0.5,
        "move_request": 1.0,
    }
    assert json.loads(zipfile.ZipFile(tmp_path / "t0.ssp").read(ssp_mod.SCENARIO_ENTRY))["events"] == []


# --- runs in libcosim --------------------------------------------------------------------------


def cosim_run(scenario: Any, *, one_sample_late: bool) -> tuple[dict[str, np.ndarray], list[float]]:
    """`cosim run`'s loop (no logs) on `scenario`, with `--actuation-delay 1` when `one_sample_late` (the
    loop of libcosim's parallel step): its arrays and the currents the controller computed."""
    arrays = master.run(scenario, logs=[], actuation_delay=1 if one_sample_late else 0).arrays
    return arrays, list(arrays["current_computed"])


def _check_equal(run: LibcosimRun, arrays: dict[str, np.ndarray], computed: list[float], current_tol: float) -> None:
    assert run.position.shape == arrays["position_true"].shape
    np.testing.assert_allclose(run.position, arrays["position_true"], rtol=0, atol=POSITION_TOL)
    np.testing.assert_allclose(run.current, computed, rtol=0, atol=current_tol)
    np.testing.assert_allclose(run.applied_current, arrays["current"], rtol=0, atol=current_tol)
    np.testing.assert_array_equal(run.horizon, arrays["horizon"])
    np.testing.assert_array_equal(run.k_star, arrays["k_star"])


@pytest.fixture(scope="module")
def noisy_paper_run(plant_fmu: Path, paper_controller: Path, tmp_path_factory: pytest.TempPathFactory) -> LibcosimRun:
    _libcosimpy()
    ssp = write_ssp(
        plant_fmu, paper_controller, sc.load("paper", list(NO_HOLD)), tmp_path_factory.mktemp("noisy") / "paper.ssp"
    )
    return run_ssp(ssp)  # isolated: in a child process


def test_paper_in_libcosim_equals_cosim_run_applying_u_one_sample_late(noisy_paper_run: LibcosimRun) -> None:
    """The Python controller as an FMU, the paper's scenario with its measurement noise."""
    arrays, computed = cosim_run(sc.load("paper", list(NO_HOLD)), one_sample_late=True)
    _check_equal(noisy_paper_run, arrays, computed, CURRENT_TOL)
    assert noisy_paper_run.k_star[40] == 60 and noisy_paper_run.k_star[39] == 0  # the move came at its sample
    assert np.ptp(noisy_paper_run.position) > 0.19  # it moved


# The motor's default loop applied one sample late without the controller knowing hunts at +-3 A
# through stick-slip (2 mm RMS); that grows the two paths' 1e-12 A rounding differences chaotically
# (1.3e-9 m seen), so there the controller knows the delay (input_delay = 1, without the adaptation).
DELAY_KNOWN = ("controller.input_delay=1", *UNADAPTED)


@pytest.mark.parametrize(
    ("name", "kind", "overrides"), [("motor", "offset-free-eompc", DELAY_KNOWN), ("paper", "eompc", ())]
)
def test_in_libcosim_equals_cosim_run_applying_u_one_sample_late(
    name: str, kind: str, overrides: tuple[str, ...], plant_fmu: Path, tmp_path: Path
) -> None:
    """The Python controller as an FMU, noiseless."""
    _libcosimpy()
    controller = build_python_controller(tmp_path, name, overrides, kind)
    scenario = sc.load(name, [*NO_HOLD, *NOISELESS, f"controller.kind={kind}", *overrides])
    run = run_ssp(write_ssp(plant_fmu, controller, scenario, tmp_path / f"{name}.ssp"), isolated=False)
    arrays, computed = cosim_run(scenario, one_sample_late=True)
    _check_equal(run, arrays, computed, CURRENT_TOL)


@pytest.fixture(scope="module")
def c_controller_fmu(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """The exported C controller FMU (FMI 2.0) of a scenario, built once per scenario."""
    from cosim.export.fmu import build_controller_fmu
    from cosim.export.generate import export_c

    built: dict[tuple[str, tuple[str, ...]], Path] = {}

    def get(name: str, settings: tuple[str, ...] = ()) -> Path:
        if (name, settings) not in built:
            folder = tmp_path_factory.mktemp(f"c_{name}")
            export = export_c(sc.load(name, list(settings)), None, folder / "c")
            built[name, settings] = build_controller_fmu(export, 2, folder / f"{name}.fmu")
        return built[name, settings]

    return get


@pytest.mark.parametrize(
    ("name", "overrides", "current_tol"),
    [
        ("paper", (), CURRENT_TOL_NOISE),
        ("motor", UNADAPTED, CURRENT_TOL_NOISE),
        ("motor", (*DELAY_KNOWN, *NOISELESS), CURRENT_TOL),
        ("flexible", (), CURRENT_TOL_NOISE),
    ],
    ids=["paper", "motor", "motor-noiseless", "flexible"],
)
def test_the_c_controller_fmu_in_libcosim_equals_cosim_run_applying_u_one_sample_late(
    name: str, overrides: tuple[str, ...], current_tol: float, c_controller_fmu: Any, tmp_path: Path
) -> None:
    """The exported C controller FMU (offset-free EOMPC) and the plant, from the .ssp, in libcosim
    (flexible: the flexible axis, its own variable names). The motor's controller without its
    adaptation: the input applied one sample late, unmodelled, makes that loop hunt (2 mm), and a
    hunting loop grows the C and Python steps' rounding past 1e-8 A (2.2e-8 A at t = 2.42 s). Without
    noise, to 1e-9 A, the motor's controller knows the delay (`input_delay = 1`): unmodelled, the
    noiseless hunt grew the rounding to 2.5e-9 A with session 9's numpy 2.4.6 and scipy 1.17.1 builds
    (within 1e-9 A before them)."""
    _libcosimpy()
    scenario = sc.load(name, [*NO_HOLD, *overrides])
    plant = models.ensure_fmu(scenario.builtin_plant, 2)
    controller = c_controller_fmu(name, tuple(o for o in overrides if o.startswith("controller.")))
    run = run_ssp(write_ssp(plant, controller, scenario, tmp_path / f"{name}.ssp"))
    arrays, computed = cosim_run(scenario, one_sample_late=True)
    _check_equal(run, arrays, computed, current_tol)


def test_the_zero_delay_cosim_run_differs_by_the_jacobi_delay(noisy_paper_run: LibcosimRun) -> None:
    """No libcosim algorithm closes the loop without the delay: the same system, Gauss-Seidel in
    `cosim run`, moves differently (measured: 8.7 mm at most on paper)."""
    arrays, _ = cosim_run(sc.load("paper", list(NO_HOLD)), one_sample_late=False)
    assert np.max(np.abs(noisy_paper_run.position - arrays["position_true"])) > 1e-3


def test_an_fmu_failing_in_initialization_is_a_one_line_error(
    plant_fmu: Path, paper_controller: Path, tmp_path: Path
) -> None:
    """libcosim ends its process when an FMU fails in initialization: the isolated run reports it."""
    _libcosimpy()
    scenario = sc.load("paper", [*NO_HOLD, *NOISELESS])
    ssp = write_ssp(plant_fmu, paper_controller, scenario, tmp_path / "bad.ssp")
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read(ssp_mod.SSD_ENTRY).decode()
        entries = {n: z.read(n) for n in z.namelist() if n != ssp_mod.SSD_ENTRY}
    first = '<ssv:Parameter name="friction_model">'
    bad = ssd.replace(first, f'<ssv:Parameter name="cogging_period"><ssv:Real value="-1.0" /></ssv:Parameter>{first}')
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr(ssp_mod.SSD_ENTRY, bad)
        for n, data in entries.items():
            z.writestr(n, data)
    with pytest.raises(
        LibcosimError,
        match=r"^libcosim failed running bad.ssp: Model error: fmi2SetReal: cogging_period = -1 is out of range",
    ):
        run_ssp(ssp)


# --- bad input ---------------------------------------------------------------------------------


def test_an_fmi3_plant_is_refused(paper_controller: Path, tmp_path: Path) -> None:
    fmi3 = models.ensure_fmu("linear_motor", 3)
    with pytest.raises(
        SspError, match=r"^plant FMU is FMI 3.0: expected FMI 2.0 \(libcosim reads FMI 1.0 and 2.0 only\)$"
    ):
        write_ssp(fmi3, paper_controller, sc.load("paper", [*NO_HOLD, *NOISELESS]), tmp_path / "x.ssp")


def test_a_controller_fmu_without_the_interface_is_refused(plant_fmu: Path, tmp_path: Path) -> None:
    with pytest.raises(SspError, match=r"^controller FMU has no variable 'position_measured': expected a Real input$"):
        write_ssp(plant_fmu, plant_fmu, sc.load("paper", [*NO_HOLD, *NOISELESS]), tmp_path / "x.ssp")


def test_a_controller_fmu_of_another_kind_is_refused(plant_fmu: Path, tmp_path: Path) -> None:
    controller = build_python_controller(tmp_path, "paper", (), "eompc")
    with pytest.raises(
        SspError, match=r"^controller FMU runs the 'eompc' controller: expected the scenario's 'offset-free-eompc'$"
    ):
        write_ssp(plant_fmu, controller, sc.load("paper", list(NO_HOLD)), tmp_path / "x.ssp")


def test_an_unknown_plant_parameter_is_refused(plant_fmu: Path, paper_controller: Path, tmp_path: Path) -> None:
    scenario = sc.load("paper", [*NO_HOLD, *NOISELESS])
    scenario = dataclasses.replace(scenario, plant=dataclasses.replace(scenario.plant, parameters={"mas": 5.0}))
    with pytest.raises(SspError, match=r"^plant.parameters.mas: the plant FMU has no parameter 'mas'$"):
        write_ssp(plant_fmu, paper_controller, scenario, tmp_path / "x.ssp")


def test_a_plant_parameter_out_of_its_range_is_refused(plant_fmu: Path, paper_controller: Path, tmp_path: Path) -> None:
    scenario = sc.load("paper", [*NO_HOLD, *NOISELESS, "plant.parameters.internal_step=-1"])
    expected = r"^plant.parameters.internal_step = -1.0: expected a value in \[1e-09, 1\] \(the FMU's min and max\)$"
    with pytest.raises(SspError, match=expected):
        write_ssp(plant_fmu, paper_controller, scenario, tmp_path / "x.ssp")


def test_an_output_not_ending_in_ssp_is_refused(plant_fmu: Path, paper_controller: Path, tmp_path: Path) -> None:
    with pytest.raises(SspError, match=r"^out = '.*x.zip': expected a file name ending in .ssp$"):
        write_ssp(plant_fmu, paper_controller, sc.load("paper", [*NO_HOLD, *NOISELESS]), tmp_path / "x.zip")


def test_without_libcosimpy_the_run_says_how_to_install_it(paper_ssp: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "libcosimpy.CosimExecution", None)  # import fails as when not installed
    with pytest.raises(
        LibcosimMissing, match=r"^libcosimpy is not installed: expected `pip install libcosimpy==0.0.6`$"
    ):
        run_ssp(paper_ssp)


def test_a_file_that_is_not_an_exported_system_is_refused(plant_fmu: Path) -> None:
    _libcosimpy()
    with pytest.raises(InputError, match=r"^'.*linear_motor.fmu': not an exported system \(.*\); expected an .ssp"):
        run_ssp(plant_fmu)  # a zip, but no SystemStructure.ssd


def test_an_unknown_log_level_is_refused(paper_ssp: Path) -> None:
    _libcosimpy()
    with pytest.raises(
        InputError, match=r"^log_level = 'LOUD': expected one of TRACE, DEBUG, INFO, WARNING, ERROR, FATAL$"
    ):
        run_ssp(paper_ssp, log_level="LOUD")


def test_cosim_export_ssp_runs_in_libcosim_as_cosim_run_with_the_delay(tmp_path: Path) -> None:
    """`cosim export paper --ssp`: the system's controller models libcosim's one-sample delay
    (input_delay = 1); libcosim gives the positions of `cosim run --set controller.input_delay=1
    --actuation-delay 1` within 1e-9 m, and keeps micrometre accuracy (0.43 um measured)."""
    _libcosimpy()
    cmd = [sys.executable, "-c", "from cosim.entry import main; main()", "export", "paper", "--no-fmu", "--ssp"]
    done = subprocess.run([*cmd, "--out", str(tmp_path)], capture_output=True, text=True, check=True)
    assert "controller.input_delay = 1" in done.stdout
    assert "without the servo hold before t = 0 (settle_before = 0" in done.stdout
    run = run_ssp(tmp_path / "paper_offset-free-eompc.ssp")
    result = master.run(sc.load("paper", [*NO_HOLD, "controller.input_delay=1"]), logs=[], actuation_delay=1)
    _check_equal(run, result.arrays, list(result.arrays["current_computed"]), CURRENT_TOL)
    assert result.summary.rms_error_true_m < 1e-6


def test_cosim_export_ssp_of_a_plant_fmu_and_an_identified_model(tmp_path: Path) -> None:
    """The bring-your-own-FMU path: `--model` (the controller's model file) and `--plant-fmu` with its
    variable names; the system in libcosim ends on the target (within 10 um, noise off)."""
    _libcosimpy()
    from importlib import resources

    model = str(resources.files("cosim").joinpath("scenarios", "flexible_axis.model.toml"))
    plant = models.ensure_fmu("flexible_axis", 2)
    cmd = [sys.executable, "-c", "from cosim.entry import main; main()", "export", "flexible", "--no-fmu", "--ssp"]
    cmd += ["--model", model, "--plant-fmu", str(plant), "--input", "motor_current", "--output", "load_position"]
    cmd += ["--set", "controller.by_kind.offset-free-eompc.n_min=5", "--set", "noise.std=0", "--out", str(tmp_path)]
    subprocess.run(cmd, capture_output=True, text=True, check=True)
    run = run_ssp(tmp_path / "flexible_offset-free-eompc.ssp")
    assert abs(run.position[-1] - 0.2) < 1e-5
    with zipfile.ZipFile(tmp_path / "flexible_offset-free-eompc.ssp") as archive:
        assert "resources/plant.fmu" in archive.namelist()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--plant-fmu", "x.fmu"], "--plant-fmu: expected --ssp with it"),
        (["--input", "u"], "--input/--output: expected --plant-fmu with them"),
    ],
)
def test_export_plant_options_without_their_partner_are_refused(args: list[str], message: str, tmp_path: Path) -> None:
    cmd = [sys.executable, "-c", "from cosim.entry import main; main()", "export", "paper", "--no-fmu"]
    done = subprocess.run([*cmd, *args, "--out", str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr
