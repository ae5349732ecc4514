"""Scenario files: reading them (built-in or user files), `--set` overrides, per-kind tuning, and the
checks across keys.

A scenario is plain data (the frozen dataclasses of :mod:`cosim.scenario_schema`), so that a run is a
function of it alone. Every error names the key and, where the key came from a file, the line.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

from cosim.scenario_overrides import apply_override, from_command_line, merge, overridden_keys
from cosim.scenario_ranges import check_horizon, check_ranges
from cosim.scenario_schema import (
    BUILTIN_FMU_PREFIX,
    ControllerSpec,
    Logs,
    ModelSpec,
    MoveRequest,
    Noise,
    PlantSpec,
    Scenario,
    SummarySpec,
    Variables,
)
from cosim.scenario_toml import KeyLines, ScenarioError, Source, build, describe

__all__ = [
    "BUILTIN_FMU_PREFIX",
    "BUILTIN_SCENARIOS",
    "DEFAULT_SCENARIO",
    "KINDS",
    "ControllerSpec",
    "Logs",
    "ModelSpec",
    "MoveRequest",
    "Noise",
    "PlantSpec",
    "Scenario",
    "ScenarioError",
    "SummarySpec",
    "Variables",
    "builtin_text",
    "load",
    "load_model",
]

BUILTIN_SCENARIOS = ("motor", "paper", "flexible")
DEFAULT_SCENARIO = "motor"

# The controller kinds, as controller.KINDS (a test keeps them equal); repeated here so that starting
# the CLI does not import numpy and scipy.
KINDS = ("offset-free-eompc", "eompc", "offset-free-mpc")


def load(
    name_or_path: str | Path,
    overrides: list[str] | tuple[str, ...] = (),
    *,
    model_file: Path | None = None,
    plant_fmu: Path | None = None,
) -> Scenario:
    """A built-in scenario by name, or a scenario file, with `key=value` overrides applied.
    `model_file` replaces the controller's model by a model file (`cosim run --model`). `plant_fmu`
    replaces the plant by another FMU (`cosim run --fmu`): the scenario's [plant.parameters] belong to
    its own plant and are dropped; overrides of plant.parameters then apply to the new FMU."""
    text, origin, base_dir = _read_source(name_or_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin}: malformed TOML: {exc}") from None
    if plant_fmu is not None:
        plant = data.setdefault("plant", {})
        if isinstance(plant, dict):
            plant["fmu"] = str(Path(plant_fmu).resolve())
            plant["parameters"] = {}
    if model_file is not None and _has_friction(model_file):
        _drop_friction_level(data.get("controller"))  # `--model` brings its plant's level (--set still wins)
    for item in overrides:
        apply_override(data, item)
    keys = overridden_keys(overrides)
    from_command_line(data, keys)
    if model_file is not None:
        data.setdefault("controller", {})["model"] = {"file": str(Path(model_file).resolve())}
        keys.append("controller.model.file")
    src = Source(origin, KeyLines(text, keys))
    scenario = build(Scenario, data, (), src)
    raw = data.get("controller", {})
    controller = _with_model_file(scenario.controller, raw, ("controller",), base_dir, src)
    tuned = _tuned(raw, scenario.controller.by_kind, base_dir, src)
    scenario = replace(scenario, controller=controller, source=text, base_dir=base_dir, tuned=tuned)
    _check(scenario, src)
    return replace(scenario, kind_errors=_other_kind_errors(scenario, src))


def _other_kind_errors(s: Scenario, src: Source) -> dict[str, str]:
    """For each kind that a run may choose instead of the scenario's and that no by_kind table tunes:
    the error its controller would raise, at its scenario key (found now, while the lines are known)."""
    errors = {}
    for kind in KINDS:
        if kind == s.controller.kind or kind in s.tuned:
            continue
        try:
            _check_sizes(s, s.controller, kind, ("controller",), src)
        except ScenarioError as exc:
            errors[kind] = f"{exc} (for controller kind {kind!r})"
    return errors


def load_model(path: Path) -> ModelSpec:
    """The [model] table of a model file (dt, A, B, C), checked like a scenario."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"model file {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except OSError as exc:
        raise ScenarioError(f"model file {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
    src = Source(str(path), KeyLines(text))
    if "model" not in data:
        raise ScenarioError(f"{path}: missing table [model] with dt, A, B, C")
    table = data["model"]
    missing = [key for key in ("dt", "A", "B", "C") if isinstance(table, dict) and key not in table]
    if missing:
        raise src.error(("model",), f"missing key {missing[0]!r}")
    if isinstance(table, dict) and "file" in table:
        raise src.error(("model", "file"), "a model file cannot point to another")
    model = build(ModelSpec, table, ("model",), src)
    _check_model(model, ("model",), src)
    return model


def builtin_text(name: str) -> str:
    if name not in BUILTIN_SCENARIOS:
        raise ScenarioError(f"unknown scenario {name!r}: expected a file or one of {', '.join(BUILTIN_SCENARIOS)}")
    return resources.files("cosim").joinpath("scenarios", f"{name}.toml").read_text(encoding="utf-8")


def _read_source(name_or_path: str | Path) -> tuple[str, str, Path | None]:
    if isinstance(name_or_path, str) and name_or_path in BUILTIN_SCENARIOS:
        folder = Path(str(resources.files("cosim").joinpath("scenarios")))
        return builtin_text(name_or_path), f"scenario {name_or_path!r}", folder
    path = Path(name_or_path)
    if not path.exists():
        if path.suffix != ".toml" and isinstance(name_or_path, str) and "/" not in name_or_path:
            raise ScenarioError(
                f"unknown scenario {name_or_path!r}: expected a file or one of {', '.join(BUILTIN_SCENARIOS)}"
            )
        raise ScenarioError(f"scenario file {str(path)!r} does not exist")
    if path.is_dir():
        raise ScenarioError(f"scenario file {str(path)!r} is a folder, expected a TOML file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario file {str(path)!r} cannot be read: {exc}") from None
    return text, str(path), path.resolve().parent


def _has_friction(model_file: Path) -> bool:
    """Whether a model file (read fully later, with its errors at their keys) has a [friction] table."""
    try:
        return "friction" in tomllib.loads(Path(model_file).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False


def _drop_friction_level(controller: Any) -> None:
    """The scenario's friction_coulomb, in [controller] and every by_kind table."""
    if not isinstance(controller, dict):
        return
    controller.pop("friction_coulomb", None)
    for table in (controller.get("by_kind") or {}).values():
        if isinstance(table, dict):
            table.pop("friction_coulomb", None)


def _with_model_file(
    c: ControllerSpec, raw: dict[str, Any], path: tuple[str, ...], base_dir: Path | None, src: Source
) -> ControllerSpec:
    """`c` with the model of its model file, if it names one (relative to the scenario file)."""
    if c.model.file is None:
        return c
    given = [key for key in ("dt", "A", "B", "C") if key in raw.get("model", {})]
    if given:
        raise src.error((*path, "model", given[0]), "give either controller.model.file or the matrices, not both")
    file = Path(c.model.file).expanduser()
    if not file.is_absolute():
        file = (base_dir or Path.cwd()) / file
    if not file.is_file():
        raise src.error((*path, "model", "file"), f"model file {str(file)!r} does not exist")
    c = replace(c, model=replace(load_model(file), file=str(file)))
    from cosim.modelfile import ModelFileError, read_friction  # the [friction] table `cosim identify` writes

    try:
        friction = read_friction(file)
    except ModelFileError as exc:
        raise src.error((*path, "model", "file"), str(exc)) from None
    if friction is not None and c.settings.friction_coulomb is None:  # a level the scenario sets wins
        c = replace(c, settings=replace(c.settings, friction_coulomb=friction.coulomb_A))
    return c


def _tuned(
    base: dict[str, Any], by_kind: dict[str, Any], base_dir: Path | None, src: Source
) -> dict[str, ControllerSpec]:
    """The controller per kind: the [controller] table with [controller.by_kind.KIND] on top."""
    tuned = {}
    for kind, table in by_kind.items():
        path = ("controller", "by_kind", kind)
        if kind not in KINDS:
            raise src.error(path, f"unknown controller kind {kind!r}, expected one of {', '.join(KINDS)}")
        if not isinstance(table, dict):
            raise src.error(path, f"expected a table, found {describe(table)}")
        for key in ("kind", "by_kind"):
            if key in table:
                raise src.error((*path, key), f"{key!r} cannot be set per kind")
        merged = merge({k: v for k, v in base.items() if k != "by_kind"}, table)
        tuned[kind] = _with_model_file(build(ControllerSpec, merged, path, src), merged, path, base_dir, src)
    return tuned


def _check_model(m: ModelSpec, path: tuple[str, ...], src: Source) -> None:
    """What the matrices' element types do not say: a positive dt, rows of equal length."""
    if not m.dt > 0:
        raise src.error((*path, "dt"), f"expected a positive sample time, found {m.dt}")
    for key in ("A", "B", "C"):
        rows = getattr(m, key)
        if not rows or len({len(row) for row in rows}) != 1 or not rows[0]:
            raise src.error((*path, key), f"expected a matrix (rows of equal length), found {rows}")


def _check(s: Scenario, src: Source) -> None:
    """The range of every value (:mod:`cosim.scenario_ranges`), then the checks across keys that the
    types alone do not express (each settings class checks its own)."""
    check_ranges(s, src)
    if s.plant.fmi_version not in (2, 3):
        raise src.error(("plant", "fmi_version"), f"expected 2 or 3, found {s.plant.fmi_version}")
    if s.controller.kind not in KINDS:
        raise src.error(
            ("controller", "kind"),
            f"unknown controller kind {s.controller.kind!r}, expected one of {', '.join(KINDS)}",
        )
    for kind, c in (("", s.controller), *s.tuned.items()):
        _check_controller(s, ("controller", "by_kind", kind) if kind else ("controller",), c, src)


def _check_controller(s: Scenario, path: tuple[str, ...], c: ControllerSpec, src: Source) -> None:
    """The model of `c` and what it implies for the scenario: whole samples, reachable targets."""
    _check_model(c.model, (*path, "model"), src)
    check_horizon(s, c.model.dt, src)
    # the base controller runs as the scenario's kind unless a by_kind table tunes that kind (the
    # other kinds a run may choose are checked when their controller is built)
    kind = path[-1] if len(path) == 3 else s.controller.kind
    if len(path) == 3 or kind not in s.tuned:
        _check_sizes(s, c, kind, path, src)
    samples = s.duration / c.model.dt
    if round(samples) < 1 or abs(samples - round(samples)) > 1e-9 * max(1.0, samples):
        raise src.error(
            ("duration",), f"expected a whole number (>= 1) of sample times {c.model.dt:g} s, found {s.duration:g} s"
        )
    held = s.settle_before / c.model.dt
    if abs(held - round(held)) > 1e-9 * max(1.0, held):
        raise src.error(
            ("settle_before",),
            f"expected a whole number of sample times {c.model.dt:g} s (0: no hold), found {s.settle_before:g} s",
        )
    bounds = _position_bounds(c)
    for i, move in enumerate(s.moves):
        if bounds is not None and not bounds[0] <= move.target <= bounds[1]:
            raise src.error(
                ("moves", str(i), "target"),
                f"target {move.target} m is outside the position bounds [{bounds[0]}, {bounds[1]}] m",
            )


_SIZES_CHECKED: dict[str, tuple[str, str] | None] = {}  # by repr of (kind, model, settings): the error


def _check_sizes(s: Scenario, c: ControllerSpec, kind: str, path: tuple[str, ...], src: Source) -> None:
    """The sizes of the bounds, of the disturbance model and of the estimator against the model's,
    checked as the controller checks them (cheap: no horizon is built; once per distinct
    controller), its error at the scenario key it names."""
    key = repr((kind, c.model, c.settings))
    if key not in _SIZES_CHECKED:
        _SIZES_CHECKED[key] = _size_error(c, kind)
    found = _SIZES_CHECKED[key]
    if found is None:
        return
    kind_of_error, error = found
    name, _, rest = error.partition(": ")
    words = name.replace(",", " ").split() if re.fullmatch(r"[\w ,]+", name) else []  # "kalman_q, kalman_r: ..."
    if name in c.settings.TOML_TYPES:
        raise src.error(_origin(s, (*path, name)), rest)
    if kind_of_error == "EstimatorError":
        estimator = c.settings.estimator
        source = {"bandwidth": "bandwidth_hz", "kalman": "kalman_q"}.get(estimator.source, estimator.source)
        field = next((w for w in words if w in estimator.TOML_TYPES), source)
        raise src.error(_origin(s, (*path, "estimator", field)), error)
    raise src.error(_origin(s, (*path, "model")), error)


def _origin(s: Scenario, key: tuple[str, ...]) -> tuple[str, ...]:
    """A key of a by_kind table that the table does not set is the [controller] key it inherits."""
    if len(key) > 3 and key[1] == "by_kind":
        node: Any = s.controller.by_kind.get(key[2], {})
        for part in key[3:]:
            if not isinstance(node, dict) or part not in node:
                return ("controller", *key[3:])
            node = node[part]
    return key


def _size_error(c: ControllerSpec, kind: str) -> tuple[str, str] | None:
    """The controller's error (its class name and message) for `c` as a `kind`, if it has one."""
    from controller.base import resolve_bounds
    from controller.errors import ControllerError
    from controller.estimator import design_estimator
    from controller.model import augment

    try:
        model = c.model.lti()
        if kind != "offset-free-mpc" and c.settings.n_min * model.m < model.n:  # as the EOMPC planner checks
            return "SettingsError", (
                f"n_min: expected at least n/m = {model.n / model.m:g} samples (to reach rest from any state) "
                f"but found {c.settings.n_min}"
            )
        resolve_bounds(model, c.settings)
        offset_free = kind != "eompc"
        aug = augment(model, c.settings.bd, c.settings.cd, disturbance=offset_free)
        design_estimator(aug, c.settings.estimator, allow_bandwidth_fallback=not offset_free)
    except ControllerError as exc:
        return type(exc).__name__, str(exc)
    return None


def _position_bounds(c: ControllerSpec) -> tuple[float, float] | None:
    """The bounds of the position (output 0: the master controls one axis), or None when the bounds
    apply to F x instead of the outputs."""
    if c.settings.F is not None:
        return None

    def first(bound: Any) -> float:
        while isinstance(bound, tuple):  # one bound per output (or per row, for a matrix given by mistake)
            bound = bound[0]
        return float(bound)

    return first(c.settings.y_min), first(c.settings.y_max)
