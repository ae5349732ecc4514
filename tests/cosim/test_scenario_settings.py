"""Every controller and estimator setting is reachable from a scenario file and from `--set`, with the
controller's own defaults and checks; the errors name the key and line."""

import dataclasses
import re

import numpy as np
import pytest

import controller as ctl
from cosim import master
from cosim import scenario as sc

# A value unlike the default for every setting, in TOML, and the value the built controller must carry.
# Values that need a partner setting name it (the Kalman pair goes together).
CONTROLLER = {
    "n_max": ("60", 60),
    "n_min": ("5", 5),
    "u_min": ("-2.5", -2.5),
    "u_max": ("[2.5]", (2.5,)),
    "y_min": ("-0.3", -0.3),
    "y_max": ("0.3", 0.3),
    "r": ("2.0", 2.0),
    "ru": ("[[0.5]]", ((0.5,),)),
    "qy": ("500", 500.0),
    "backend": ('"daqp"', "daqp"),
    "bd": ("[[0.01], [0.0]]", ((0.01,), (0.0,))),
    "cd": ("[[0.001]]", ((0.001,),)),
    "E": ("[[2.0]]", ((2.0,),)),
    "F": ("[[0.0144, 0.0101]]", ((0.0144, 0.0101),)),
    "warm_start": ("false", False),
    "friction_coulomb": ("0.3", 0.3),
    "friction_hold_band": ("2e-6", 2e-6),
    "friction_rest_velocity": ("5e-4", 5e-4),
    "input_delay": ("1", 1),
    "n_min_moving": ("2", 2),
    "adaptation": ("true", True),
    "estimator_moving": ("{ bandwidth_hz = 40.0 }", ctl.EstimatorSettings(bandwidth_hz=40.0)),
}
ESTIMATOR = {
    "bandwidth_hz": ("10.0", 10.0),
    "poles": ("[0.5, 0.6, 0.7]", (0.5, 0.6, 0.7)),
    "gain": ("[76.75, 47.40, 541.07]", (76.75, 47.40, 541.07)),
    "gain_form": ('"filter"', "filter"),
    "kalman_q": ("[1e-4, 1e-6, 1e-2]", (1e-4, 1e-6, 1e-2)),
    "kalman_r": ("2.5e-13", 2.5e-13),
}
PARTNER = {"kalman_q": ("kalman_r", "2.5e-13"), "kalman_r": ("kalman_q", "1e-4")}
NOT_SETTINGS_OF_A_FILE = {"rebuild_qp"}  # a benchmark hook, not part of the scenario schema
BASE = 'name = "x"\nduration = 1.0\n'


def setting_cases():
    for cls, table, values in (
        (ctl.ControllerSettings, "controller", CONTROLLER),
        (ctl.EstimatorSettings, "controller.estimator", ESTIMATOR),
    ):
        for f in dataclasses.fields(cls):
            if f.name not in NOT_SETTINGS_OF_A_FILE and f.name != "estimator":
                yield pytest.param(cls, table, f.name, values.get(f.name), id=f"{table}.{f.name}")


def default_of(cls, name):
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return f.default_factory() if f.default is dataclasses.MISSING else f.default


def carried(controller, cls, name):
    settings = controller.settings if cls is ctl.ControllerSettings else controller.settings.estimator
    return getattr(settings, name)


@pytest.mark.parametrize(("cls", "table", "name", "value"), list(setting_cases()))
def test_every_setting_is_reachable_from_a_file_and_from_set(tmp_path, cls, table, name, value):
    assert value is not None, f"{table}.{name}: add a non-default value here and make the loader read it"
    text, expected = value
    assert expected != default_of(cls, name)
    partner = PARTNER.get(name)
    lines = [f"{name} = {text}", *([f"{partner[0]} = {partner[1]}"] if partner else [])]
    path = tmp_path / "s.toml"
    path.write_text(f"{BASE}[{table}]\n" + "\n".join(lines) + "\n")
    overrides = [f"{table}.{key_value}" for key_value in (line.replace(" = ", "=") for line in lines)]
    # The paper's own gain would clash with poles or a Kalman filter: `[]` removes it (TOML has no null).
    for s in (sc.load(path), sc.load("paper", ["controller.estimator.gain=[]", *overrides])):
        built = master.build_controller(s, "offset-free-eompc")
        assert carried(built, cls, name) == expected
        assert s.controller.settings == built.settings  # the scenario's settings are the controller's


def test_a_file_without_controller_keys_gets_the_controllers_defaults_and_the_papers_model(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(BASE)
    s = sc.load(path)
    assert s.controller.settings == ctl.ControllerSettings()
    model = s.controller.model.lti()
    for key in ("A", "B", "C", "dt"):
        np.testing.assert_array_equal(getattr(model, key), getattr(ctl.PAPER_MODEL, key))


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("[controller]\nn_min = 90\n", "controller.n_min (line 4): expected at most n_max = 80 but found 90"),
        (
            '[controller]\nbackend = "cvx"\n',
            "controller.backend (line 4): expected one of ('fast', 'daqp', 'osqp') but found 'cvx'",
        ),
        (
            "[controller]\nu_min = 3.0\n",
            "controller.u_min (line 4): u_min < u_max: expected lower below upper but found 3.0 and 3.0",
        ),
        (
            "[controller]\nr = [[1.0, 2.0], [0.0, 1.0]]\n",
            "controller.r (line 4): expected a scalar or a symmetric square matrix but found ((1.0, 2.0), (0.0, 1.0))",
        ),
        (
            "[controller.estimator]\nkalman_q = 1.0\n",
            "controller.estimator.kalman_q (line 4): kalman_q, kalman_r: expected both or neither but found "
            "kalman_q=1.0, kalman_r=None",
        ),
        (
            "[controller.estimator]\ngain = [1.0, 2.0, 3.0]\npoles = [0.5, 0.5, 0.5]\n",
            "controller.estimator (line 3): expected at most one of gain, poles, kalman_q/kalman_r but found "
            "['gain', 'poles']",
        ),
        (
            "[controller]\ny_max = []\n",
            "controller.y_max (line 4): expected a number, a list of numbers or a matrix (rows of equal length), "
            "found a list",
        ),
        (
            "[controller]\nF = [[1.0, 0.0], [1.0]]\n",
            "controller.F (line 4): expected a number, a list of numbers or a matrix (rows of equal length), "
            "found a list",
        ),
        (
            '[controller]\nqy = "lots"\n',
            "controller.qy (line 4): expected a number, a list of numbers or a matrix (rows of equal length), "
            "found the string 'lots'",
        ),
        ("[controller]\nwarm_start = 1\n", "controller.warm_start (line 4): expected true or false, found int 1"),
        ("[controller]\nrebuild_qp = true\n", "controller.rebuild_qp (line 4): unknown key 'rebuild_qp'"),
    ],
)
def test_bad_settings_name_the_key_and_line(tmp_path, table, message):
    path = tmp_path / "bad.toml"
    path.write_text(BASE + table)
    with pytest.raises(sc.ScenarioError) as info:
        sc.load(path)
    assert str(info.value).startswith(f"{path}: {message}")


def test_vector_bounds_and_state_bounds_check_the_targets_only_where_they_bound_the_position():
    with pytest.raises(sc.ScenarioError, match=r"outside the position bounds \[-0.25, 0.1\] m$"):
        sc.load("paper", ["controller.y_max=[0.1]"])
    # With F the bounds apply to F x: the target is the controller's to reach (or report), not the file's.
    s = sc.load("paper", ["controller.y_max=0.1", "controller.F=[[0.0144, 0.0101]]"])
    assert s.controller.settings.F == ((0.0144, 0.0101),)


def test_the_python_api_reaches_the_same_settings():
    s = sc.load("paper")
    tuned = dataclasses.replace(s.controller.settings, n_min=4, estimator=ctl.EstimatorSettings(bandwidth_hz=8.0))
    s = dataclasses.replace(s, controller=dataclasses.replace(s.controller, settings=tuned))
    built = master.build_controller(s)
    assert built.settings == tuned and built.estimator_source == "bandwidth 8 Hz"


def documented(name):
    """(table, key, value, live) for each key line of a built-in file, commented-out examples too,
    and the keys whose line has no comment."""
    table, keys, bare = "", [], []
    previous = ""
    for line in sc.builtin_text(name).splitlines():
        if header := re.match(r"^\[+([^\]]+)\]+", line):
            table = header.group(1)
        elif key := re.match(r"^(#\s*)?([A-Za-z_]\w*) = (.+?)(\s+#.*)?$", line):
            comment, live = key.group(4), key.group(1) is None
            keys.append((table, key.group(2), key.group(3), live))
            if live and not comment and not previous.startswith(f"# {key.group(2)}:"):
                bare.append(f"{table}.{key.group(2)}")
        previous = line
    return keys, bare


@pytest.mark.parametrize("name", sc.BUILTIN_SCENARIOS)
def test_the_builtin_files_document_every_setting_with_a_comment(name):
    keys, bare = documented(name)
    assert bare == []
    shown = {(table, key) for table, key, _, _ in keys}
    for cls, table in ((ctl.ControllerSettings, "controller"), (ctl.EstimatorSettings, "controller.estimator")):
        missing = {key for key in cls.TOML_TYPES if key != "estimator"} - {k for t, k in shown if t == table}
        assert not missing, f"{name}: [{table}] shows no {sorted(missing)}"


@pytest.mark.parametrize("name", sc.BUILTIN_SCENARIOS)
def test_the_builtin_files_examples_build_a_controller(name):
    """Each commented-out example, uncommented, loads and builds (placeholders `[...]` aside)."""
    keys, _ = documented(name)
    examples = [(t, k, v) for t, k, v, live in keys if not live and "..." not in v and k != "file"]
    assert examples
    groups = [[e] for e in examples if not e[1].startswith("kalman")]
    groups.append([e for e in examples if e[1].startswith("kalman")])
    for group in groups:
        overrides = [f"{t}.{k}={v}" for t, k, v in group]
        if group[0][0] == "controller.estimator":
            overrides.insert(0, "controller.estimator.gain=[]")
        master.build_controller(sc.load(name, overrides), "offset-free-mpc")


def test_a_sweep_varies_any_setting():
    from cosim import sweep

    vary = ["controller.r=0.5,2", "controller.estimator.kalman_r=1e-12,1e-10"]
    kalman = ["controller.estimator.gain=[]", "controller.estimator.kalman_q=1e-6", "controller.estimator.kalman_r=1"]
    _, runs = sweep.grid("paper", vary, controllers=["eompc"], overrides=kalman)
    settings = [master.build_controller(r.scenario, r.controller).settings for r in runs]
    assert [(s.r, s.estimator.kalman_r) for s in settings] == [(0.5, 1e-12), (0.5, 1e-10), (2.0, 1e-12), (2.0, 1e-10)]
