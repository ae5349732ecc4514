"""Scenario files: the built-ins, overrides, and errors that name the key and the line."""

import re

import pytest

from cosim import scenario as sc


def test_builtins_load_with_the_papers_figures():
    for name in ("motor", "paper"):
        s = sc.load(name)
        assert s.name == name
        assert s.duration == 2.5
        assert s.controller.model.dt == 0.01
        assert (s.controller.settings.n_max, s.controller.settings.n_min) == (80, 6)
        assert s.moves == [sc.MoveRequest(time=0.4, target=0.2, motion_time=0.6)]
        assert s.noise.std == pytest.approx(0.5e-6, rel=1e-12)
        assert s.controller.settings.estimator.gain == (76.75, 47.40, 541.07)
    assert sc.load("paper").plant.parameters == {"friction_model": "paper"}
    assert sc.load("motor").plant.parameters == {"friction_model": "physical"}


def test_builtin_text_is_the_file_a_user_copies(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(sc.builtin_text("paper"))
    s = sc.load(path)
    assert s.name == "paper"
    assert s.base_dir == tmp_path
    assert s.source == path.read_text()


def test_overrides_reach_nested_keys_and_moves():
    s = sc.load("motor", ["plant.parameters.mass=5.5", "moves.0.motion_time=0.3", "controller.kind=eompc"])
    assert s.plant.parameters["mass"] == 5.5
    assert s.moves[0].motion_time == 0.3
    assert s.controller.kind == "eompc"
    # A bare word is a string: friction models are named.
    assert sc.load("motor", ["plant.parameters.friction_model=off"]).plant.parameters["friction_model"] == "off"


def test_relative_fmu_paths_resolve_next_to_the_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('name = "x"\nduration = 1.0\n[plant]\nfmu = "plants/axis.fmu"\n')
    assert sc.load(path).fmu_path() == tmp_path / "plants" / "axis.fmu"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            'name = "x"\nduration = 1.0\n[controller]\nn_maxx = 3\n',
            "controller.n_maxx (line 4): unknown key 'n_maxx' (did you mean 'n_max'?)",
        ),
        ('name = "x"\nduration = "long"\n', "duration (line 2): expected a number, found the string 'long'"),
        ('name = "x"\n', "top level: missing key 'duration'"),
        (
            'name = "x"\nduration = 1.0\n[controller]\nn_max = 8.5\n',
            "controller.n_max (line 4): expected an integer, found float 8.5",
        ),
        (
            'name = "x"\nduration = 1.0\n\n[[moves]]\ntime = 0.1\ntarget = 0.3\nmotion_time = 0.5\n',
            "moves.0.target (line 6): target 0.3 m is outside the position bounds [-0.25, 0.25] m",
        ),
        (
            'name = "x"\nduration = 1.0\n[[moves]]\ntime = 0.1\ntarget = 0.1\n',
            "moves.0 (line 3): missing key 'motion_time'",
        ),
        (
            'name = "x"\nduration = 1.0\n[logs]\nrrd = "yes"\n',
            "logs.rrd (line 4): expected true or false, found the string 'yes'",
        ),
        ('name = "x"\nduration = -1.0\n', "duration (line 2): expected a positive run length in seconds, found -1.0"),
        (
            'name = "x"\nduration = 1.0\n[plant]\nfmi_version = 4\n',
            "plant.fmi_version (line 4): expected 2 or 3, found 4",
        ),
    ],
)
def test_bad_files_name_the_key_and_line(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(sc.ScenarioError) as info:
        sc.load(path)
    assert str(info.value) == f"{path}: {message}"


def test_malformed_toml_gives_the_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\nduration = 1.0\n[plant\n')
    with pytest.raises(sc.ScenarioError, match=re.escape(f"{path}: malformed TOML:") + ".*line 3"):
        sc.load(path)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("nonsense", "bad --set 'nonsense': expected key=value, for example plant.parameters.mass=5.5"),
        ("moves.3.target=0.1", "bad --set 'moves.3.target=0.1': moves.3 needs an index below 1"),
        (
            "controller.n_min=two",
            "scenario 'paper': controller.n_min (from --set): expected an integer, found the string 'two'",
        ),
    ],
)
def test_bad_overrides(override, message):
    with pytest.raises(sc.ScenarioError) as info:
        sc.load("paper", [override])
    assert str(info.value) == message


def test_unknown_scenario_and_missing_file(tmp_path):
    with pytest.raises(
        sc.ScenarioError, match=r"^unknown scenario 'nope': expected a file or one of motor, paper, flexible$"
    ):
        sc.load("nope")
    missing = tmp_path / "missing.toml"
    with pytest.raises(sc.ScenarioError, match=f"^scenario file '{re.escape(str(missing))}' does not exist$"):
        sc.load(missing)


def test_by_kind_tunes_one_controller_and_is_checked():
    s = sc.load("motor")
    tuned = s.controller_for("offset-free-eompc").settings
    base = s.controller_for("offset-free-mpc").settings
    # gain = [] in the file: no explicit gain (TOML has no null), so the bandwidth places the poles.
    assert (tuned.n_min, tuned.estimator.bandwidth_hz, tuned.estimator.gain) == (3, 30.0, None)
    assert (tuned.friction_coulomb, base.friction_coulomb) == (0.3, None)
    assert tuned.estimator.source == "bandwidth"
    assert (base.n_min, base.estimator.gain) == (6, (76.75, 47.40, 541.07))
    assert tuned.u_max == base.u_max == 3.0  # everything else is the [controller] table
    assert s.controller_for().kind == "offset-free-eompc"
    assert s.controller_for("eompc").kind == "eompc"
    for override, message in (
        (
            "controller.by_kind.pid.n_min=3",
            "controller.by_kind.pid (from --set): unknown controller kind 'pid', expected one of "
            "offset-free-eompc, eompc, offset-free-mpc",
        ),
        (
            "controller.by_kind.eompc.kind=eompc",
            "controller.by_kind.eompc.kind (from --set): 'kind' cannot be set per kind",
        ),
        (
            "controller.by_kind.eompc.n_mn=3",
            "controller.by_kind.eompc.n_mn (from --set): unknown key 'n_mn' (did you mean 'n_min'?)",
        ),
        (
            "controller.by_kind.eompc.y_max=0.1",
            f"moves.0.target (line {_line_of('motor', 'target = 0.2')}): target 0.2 m is outside the position "
            "bounds [-0.25, 0.1] m",
        ),
    ):
        with pytest.raises(sc.ScenarioError) as info:
            sc.load("motor", [override])
        assert str(info.value) == f"scenario 'motor': {message}"


def _line_of(name: str, text: str) -> int:
    """The line of the built-in scenario file that starts with ``text``."""
    lines = sc.builtin_text(name).splitlines()
    return next(i for i, line in enumerate(lines, 1) if line.startswith(text))


def test_the_kinds_are_the_controllers():
    import controller

    assert sc.KINDS == controller.KINDS


@pytest.mark.parametrize(("duration", "found"), [("0.004", "0.004"), ("2.505", "2.505")])
def test_duration_is_a_whole_number_of_samples(duration, found):
    with pytest.raises(sc.ScenarioError) as info:
        sc.load("paper", [f"duration={duration}"])
    assert str(info.value) == (
        "scenario 'paper': duration (from --set): "
        f"expected a whole number (>= 1) of sample times 0.01 s, found {found} s"
    )


def test_every_builtin_loads_and_its_model_file_resolves_inside_the_package():
    for name in sc.BUILTIN_SCENARIOS:
        s = sc.load(name)
        assert s.name == name and s.description
    flexible = sc.load("flexible")
    assert flexible.controller.model.file.endswith("cosim/scenarios/flexible_axis.model.toml")
    assert len(flexible.controller.model.A) == 4
    assert flexible.plant.variables.input == "motor_current"


def test_an_empty_list_unsets_an_optional_setting_of_any_type():
    """`[]` stands for None (TOML has no null) for an optional integer and an optional table too."""
    kind = "controller.by_kind.offset-free-eompc."
    unset = sc.load("motor", [kind + "n_min_moving=[]", kind + "estimator_moving=[]"])
    tuned = unset.controller_for().settings
    assert tuned.n_min_moving is None and tuned.estimator_moving is None
    default = sc.load("motor").controller_for().settings
    assert default.n_min_moving == 2 and default.estimator_moving is not None
