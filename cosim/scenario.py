"""Scenario files: the TOML schema, its validation, overrides and the built-in scenarios.

A scenario is plain data (frozen dataclasses), so that a run is a function of it alone. Every error
names the key and, where the key came from a file, the line: tomllib reports no positions for keys,
so `_KeyLines` recovers them from the text (a few lines of scanning; no TOML library keeps them).
"""

from __future__ import annotations

import difflib
import re
import tomllib
import types
import typing
from dataclasses import MISSING, dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from cosim.errors import InputError

BUILTIN_FMU_PREFIX = "builtin:"
BUILTIN_SCENARIOS = ("motor", "paper", "flexible")
DEFAULT_SCENARIO = "motor"


class ScenarioError(InputError):
    """A scenario that cannot be read or is not valid; the message names the key and line."""


# --------------------------------------------------------------------------------------------------
# The schema. Field docs are the user-facing documentation of each key (see `cosim scenario show`).


@dataclass(frozen=True)
class Variables:
    """Names of the FMU variables that play each role."""

    input: str = "u"  # the motor current the controller sets [A]
    position: str = "position"  # the measured position [m]
    velocity: str = "velocity"  # optional, logged when present [m/s]; "" = none
    disturbance: str = "disturbance"  # optional acting disturbance, logged when present [A]; "" = none


@dataclass(frozen=True)
class Plant:
    fmu: str = "builtin:linear_motor"  # "builtin:NAME" or a path to a co-simulation FMU
    fmi_version: int = 2  # for built-in plants: 2 or 3
    variables: Variables = field(default_factory=Variables)
    parameters: dict[str, Any] = field(default_factory=dict)  # FMU parameters by name


@dataclass(frozen=True)
class Model:
    """The controller's discrete model x+ = A x + B u, y = C x; or `file`, a model file whose [model]
    table has these keys (as `cosim identify` writes), relative to the scenario file."""

    file: str | None = None
    dt: float = 0.01
    A: list[list[float]] = field(default_factory=lambda: [[1.8311, -0.8311], [1.0, 0.0]])
    B: list[list[float]] = field(default_factory=lambda: [[0.0156], [0.0]])
    C: list[list[float]] = field(default_factory=lambda: [[0.0144, 0.0101]])


@dataclass(frozen=True)
class Estimator:
    bandwidth_hz: float = 13.5  # pole placement when no gain or poles are given
    poles: list[float] | None = None  # explicit estimator poles (z-plane, real)
    gain: list[float] | None = None  # explicit gain L of the augmented model; [] = none (TOML has no null)
    gain_form: str = "predictor"  # "predictor" (the paper's L) or "filter"


@dataclass(frozen=True)
class Controller:
    kind: str = "offset-free-eompc"  # offset-free-eompc | eompc | offset-free-mpc
    n_max: int = 80
    n_min: int = 6
    u_min: float = -3.0  # [A]
    u_max: float = 3.0
    y_min: float = -0.25  # [m]
    y_max: float = 0.25
    ru: float = 1.0  # offset-free MPC input weight
    qy: float = 1000.0  # offset-free MPC output weight
    backend: str | None = None  # QP backend; None: the controller's exact default
    model: Model = field(default_factory=Model)
    estimator: Estimator = field(default_factory=Estimator)
    # Keys that differ for one controller kind, e.g. [controller.by_kind.offset-free-eompc] n_min = 4:
    # each baseline may get its own tuning. Checked on load; see Scenario.controller_for.
    by_kind: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Move:
    time: float  # when the move is requested [s]
    target: float  # target position [m]
    motion_time: float  # requested motion time [s]


@dataclass(frozen=True)
class Noise:
    std: float = 0.5e-6  # measurement noise standard deviation [m]
    seed: int = 1


@dataclass(frozen=True)
class Logs:
    rrd: bool = True
    mcap: bool = True
    dir: str = "logs"  # relative to the working directory


@dataclass(frozen=True)
class Summary:
    settle_band: float = 2e-6  # |error| below which a move counts as settled [m]
    rms_window: float = 0.5  # RMS error over the last this many seconds [s]


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float  # simulated time [s]
    description: str = ""
    plant: Plant = field(default_factory=Plant)
    controller: Controller = field(default_factory=Controller)
    moves: list[Move] = field(default_factory=list)
    noise: Noise = field(default_factory=Noise)
    logs: Logs = field(default_factory=Logs)
    summary: Summary = field(default_factory=Summary)
    source: str = ""  # the TOML text it was read from (recorded in the logs)
    base_dir: Path | None = None  # folder of the scenario file: relative FMU paths resolve there
    tuned: dict[str, Controller] = field(default_factory=dict)  # controller settings per kind (by_kind)

    def controller_for(self, kind: str | None = None) -> Controller:
        """The controller settings for `kind` (default: the scenario's), with its by_kind keys applied."""
        kind = kind or self.controller.kind
        return replace(self.tuned.get(kind, self.controller), kind=kind)

    @property
    def builtin_plant(self) -> str | None:
        fmu = self.plant.fmu
        return fmu[len(BUILTIN_FMU_PREFIX) :] if fmu.startswith(BUILTIN_FMU_PREFIX) else None

    def fmu_path(self) -> Path:
        """Path of a user FMU (relative paths resolve against the scenario file's folder)."""
        path = Path(self.plant.fmu).expanduser()
        return path if path.is_absolute() or self.base_dir is None else self.base_dir / path


# Fields of Scenario that the loader fills in; a file may not set them.
_INTERNAL = {"source", "base_dir", "tuned"}


# --------------------------------------------------------------------------------------------------
# Reading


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
    for item in overrides:
        _apply_override(data, item)
    keys = [item.partition("=")[0].strip() for item in overrides]
    if model_file is not None:
        data.setdefault("controller", {})["model"] = {"file": str(Path(model_file).resolve())}
        keys.append("controller.model.file")
    lines = _KeyLines(text, keys)
    scenario = _build(Scenario, data, (), lines, origin)
    controller = _with_model_file(scenario.controller, data.get("controller", {}), base_dir, lines, origin)
    tuned = {
        kind: _with_model_file(
            c, _merge(data.get("controller", {}), data["controller"]["by_kind"][kind]), base_dir, lines, origin
        )
        for kind, c in _tuned(data.get("controller", {}), scenario.controller.by_kind, lines, origin).items()
    }
    scenario = replace(scenario, controller=controller, source=text, base_dir=base_dir, tuned=tuned)
    _check(scenario, lines, origin)
    return scenario


def load_model(path: Path) -> Model:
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
    lines = _KeyLines(text)
    if "model" not in data:
        raise ScenarioError(f"{path}: missing table [model] with dt, A, B, C")
    table = data["model"]
    missing = [key for key in ("dt", "A", "B", "C") if isinstance(table, dict) and key not in table]
    if missing:
        raise ScenarioError(f"{path}: model{lines.at(('model',))}: missing key {missing[0]!r}")
    if isinstance(table, dict) and "file" in table:
        raise ScenarioError(f"{path}: model.file{lines.at(('model', 'file'))}: a model file cannot point to another")
    model = _build(Model, table, ("model",), lines, str(path))
    _check_model(model, ("model",), lines, str(path))
    return model


def _check_model(m: Model, path: tuple[str, ...], lines: _KeyLines, origin: str) -> None:
    """What the matrices' element types do not say: a positive dt, rows of equal length."""
    if not m.dt > 0:
        raise ScenarioError(f"{_where((*path, 'dt'), lines, origin)}: expected a positive sample time, found {m.dt}")
    for key in ("A", "B", "C"):
        rows = getattr(m, key)
        if not rows or len({len(row) for row in rows}) != 1 or not rows[0]:
            raise ScenarioError(
                f"{_where((*path, key), lines, origin)}: expected a matrix (rows of equal length), found {rows}"
            )


def _with_model_file(c: Controller, raw: dict, base_dir: Path | None, lines: _KeyLines, origin: str) -> Controller:
    if c.model.file is None:
        return c
    given = [key for key in ("dt", "A", "B", "C") if key in raw.get("model", {})]
    if given:
        raise ScenarioError(
            f"{_where(('controller', 'model', given[0]), lines, origin)}: "
            f"give either controller.model.file or the matrices, not both"
        )
    path = Path(c.model.file).expanduser()
    if not path.is_absolute():
        path = (base_dir or Path.cwd()) / path
    if not path.is_file():
        raise ScenarioError(
            f"{_where(('controller', 'model', 'file'), lines, origin)}: model file {str(path)!r} does not exist"
        )
    return replace(c, model=replace(load_model(path), file=str(path)))


# The controller kinds, as controller.KINDS (a test keeps them equal); repeated here so that reading
# a scenario or starting the CLI does not import numpy and scipy.
KINDS = ("offset-free-eompc", "eompc", "offset-free-mpc")


def _tuned(base: dict, by_kind: dict, lines: _KeyLines, origin: str) -> dict[str, Controller]:
    """Controller settings per kind: the [controller] table with [controller.by_kind.KIND] on top."""
    tuned = {}
    for kind, table in by_kind.items():
        path = ("controller", "by_kind", kind)
        if kind not in KINDS:
            raise ScenarioError(
                f"{_where(path, lines, origin)}: unknown controller kind {kind!r}, expected one of {', '.join(KINDS)}"
            )
        if not isinstance(table, dict):
            raise ScenarioError(f"{_where(path, lines, origin)}: expected a table, found {_describe(table)}")
        for key in ("kind", "by_kind"):
            if key in table:
                raise ScenarioError(f"{_where((*path, key), lines, origin)}: {key!r} cannot be set per kind")
        merged = _merge({k: v for k, v in base.items() if k != "by_kind"}, table)
        tuned[kind] = _build(Controller, merged, path, lines, origin)
    return tuned


def _merge(base: dict, top: dict) -> dict:
    out = dict(base)
    for key, value in top.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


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


def _apply_override(data: dict, item: str) -> None:
    """Apply `a.b.c=value` (value in TOML syntax; a bare word is taken as a string)."""
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key or not re.fullmatch(r"[A-Za-z0-9_.\-]+", key):
        raise ScenarioError(f"bad --set {item!r}: expected key=value, for example plant.parameters.mass=5.5")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = _list_item(node, part, ".".join(parts[: i + 1]), item)
            continue
        node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            raise ScenarioError(f"bad --set {item!r}: {'.'.join(parts[: i + 1])} is not a table")
    last = parts[-1]
    if isinstance(node, list):
        index = _index(node, last, key, item)
        node[index] = value
    else:
        node[last] = value


def _index(node: list, part: str, key: str, item: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise ScenarioError(f"bad --set {item!r}: {key} needs an index below {len(node)}")
    return int(part)


def _list_item(node: list, part: str, key: str, item: str) -> Any:
    return node[_index(node, part, key, item)]


class _KeyLines:
    """Line numbers of dotted keys (`controller.model.dt`, `moves.1.target`) in a TOML text."""

    _HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?")
    _KEY = re.compile(r"^\s*([A-Za-z0-9_\-\"'.]+)\s*=")

    def __init__(self, text: str, overridden: list[str] = ()) -> None:
        self.lines: dict[str, int] = {}
        self.overridden = set(overridden)
        table: tuple[str, ...] = ()
        counts: dict[str, int] = {}
        for number, line in enumerate(text.splitlines(), start=1):
            header = self._HEADER.match(line)
            if header:
                name = header.group(2).replace('"', "").replace("'", "")
                if header.group(1) == "[[":
                    counts[name] = counts.get(name, -1) + 1
                    table = (*name.split("."), str(counts[name]))
                else:
                    table = tuple(name.split("."))
                self.lines.setdefault(".".join(table), number)
                continue
            key = self._KEY.match(line)
            if key:
                dotted = key.group(1).replace('"', "").replace("'", "")
                self.lines.setdefault(".".join((*table, dotted)), number)

    def at(self, path: tuple[str, ...]) -> str:
        """' (line N)' for the key or the nearest enclosing table that has a line, else ''."""
        dotted = ".".join(path)
        if any(key == dotted or key.startswith(dotted + ".") for key in self.overridden):
            return " (from --set)"
        for end in range(len(path), 0, -1):
            number = self.lines.get(".".join(path[:end]))
            if number:
                return f" (line {number})"
        return ""


def _where(path: tuple[str, ...], lines: _KeyLines, origin: str) -> str:
    return f"{origin}: {'.'.join(path) or 'top level'}{lines.at(path)}"


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp)).replace("typing.", "")


def _build(cls: type, data: Any, path: tuple[str, ...], lines: _KeyLines, origin: str) -> Any:
    """Build dataclass `cls` from a TOML table, checking keys and types."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{_where(path, lines, origin)}: expected a table, found {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    known = {f.name for f in fields(cls)} - _INTERNAL
    for key in data:
        if key not in known:
            close = difflib.get_close_matches(key, sorted(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f"; expected one of {', '.join(sorted(known))}"
            raise ScenarioError(f"{_where((*path, key), lines, origin)}: unknown key {key!r}{hint}")
    values = {}
    for f in fields(cls):
        if f.name in _INTERNAL:
            continue
        if f.name not in data:
            if f.default is MISSING and f.default_factory is MISSING:
                raise ScenarioError(f"{_where(path, lines, origin)}: missing key {f.name!r}")
            continue
        values[f.name] = _convert(hints[f.name], data[f.name], (*path, f.name), lines, origin)
    return cls(**values)


def _convert(tp: Any, value: Any, path: tuple[str, ...], lines: _KeyLines, origin: str) -> Any:
    where = _where(path, lines, origin)
    origin_tp = typing.get_origin(tp)
    if origin_tp in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(tp) if a is not type(None)]
        return _convert(options[0], value, path, lines, origin)
    if isinstance(tp, type) and hasattr(tp, "__dataclass_fields__"):
        return _build(tp, value, path, lines, origin)
    if origin_tp is list:
        (item_tp,) = typing.get_args(tp)
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: expected a list, found {_describe(value)}")
        return [_convert(item_tp, v, (*path, str(i)), lines, origin) for i, v in enumerate(value)]
    if origin_tp is dict:
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: expected a table, found {_describe(value)}")
        return dict(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}: expected a number, found {_describe(value)}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected an integer, found {_describe(value)}")
        return value
    if tp is bool or tp is str:
        if not isinstance(value, tp):
            raise ScenarioError(
                f"{where}: expected {'true or false' if tp is bool else 'a string'}, found {_describe(value)}"
            )
        return value
    raise TypeError(f"unsupported schema type {_type_name(tp)} at {where}")


def _describe(value: Any) -> str:
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return f"{type(value).__name__} {value!r}"


def _check(s: Scenario, lines: _KeyLines, origin: str) -> None:
    """Checks across keys that the types alone do not express."""

    def fail(path: str, message: str) -> None:
        raise ScenarioError(f"{_where(tuple(path.split('.')), lines, origin)}: {message}")

    if not s.duration > 0:
        fail("duration", f"expected a positive run length in seconds, found {s.duration}")
    if s.noise.std < 0:
        fail("noise.std", f"expected a standard deviation >= 0, found {s.noise.std}")
    if s.plant.fmi_version not in (2, 3):
        fail("plant.fmi_version", f"expected 2 or 3, found {s.plant.fmi_version}")
    if s.controller.kind not in KINDS:
        fail("controller.kind", f"unknown controller kind {s.controller.kind!r}, expected one of {', '.join(KINDS)}")
    previous = -float("inf")
    for i, move in enumerate(s.moves):
        if move.motion_time < 0:
            fail(f"moves.{i}.motion_time", f"expected a motion time >= 0, found {move.motion_time}")
        if move.time < 0 or move.time < previous:
            fail(f"moves.{i}.time", f"expected request times >= 0 in increasing order, found {move.time}")
        previous = move.time
    for kind, c in (("", s.controller), *s.tuned.items()):
        prefix = f"controller.by_kind.{kind}" if kind else "controller"
        _check_model(c.model, (*prefix.split("."), "model"), lines, origin)
        samples = s.duration / c.model.dt
        if round(samples) < 1 or abs(samples - round(samples)) > 1e-9 * max(1.0, samples):
            fail("duration", f"expected a whole number (>= 1) of sample times {c.model.dt:g} s, found {s.duration:g} s")
        if not c.u_min < c.u_max:
            fail(f"{prefix}.u_max", f"expected u_min < u_max, found {c.u_min} and {c.u_max}")
        if not c.y_min < c.y_max:
            fail(f"{prefix}.y_max", f"expected y_min < y_max, found {c.y_min} and {c.y_max}")
        for i, move in enumerate(s.moves):
            if not c.y_min <= move.target <= c.y_max:
                fail(
                    f"moves.{i}.target",
                    f"target {move.target} m is outside the position bounds [{c.y_min}, {c.y_max}] m",
                )
