"""TOML tables to the scenario's frozen dataclasses, every error naming its key and line.

The schema's dataclasses convert by their field types; the controller's settings by their own
``TOML_TYPES`` tables (their annotations say ``Any``: the Python API takes arrays of any shape), then
check themselves on construction, and a ``SettingsError`` becomes a :class:`ScenarioError` at the
key it names. tomllib reports no positions for keys, so :class:`KeyLines` recovers them from the
text (a few lines of scanning; no TOML library keeps them).
"""

from __future__ import annotations

import difflib
import functools
import re
import types
import typing
from dataclasses import MISSING, fields
from typing import Any, TypeVar

from cosim.errors import InputError

T = TypeVar("T")


class ScenarioError(InputError):
    """A scenario that cannot be read or is not valid; the message names the key and line."""


class KeyLines:
    """Line numbers of dotted keys (`controller.model.dt`, `moves.1.target`) in a TOML text; keys
    given as `--set` overrides are reported as such."""

    _HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?")
    _KEY = re.compile(r"^\s*([A-Za-z0-9_\-\"'.]+)\s*=")

    def __init__(self, text: str, overridden: typing.Iterable[str] = ()) -> None:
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


class Source(typing.NamedTuple):
    """Where the values come from: for error messages."""

    origin: str  # "scenario 'motor'" or the file's path
    lines: KeyLines

    def where(self, path: tuple[str, ...]) -> str:
        return f"{self.origin}: {'.'.join(path) or 'top level'}{self.lines.at(path)}"

    def error(self, path: tuple[str, ...], message: str) -> ScenarioError:
        return ScenarioError(f"{self.where(path)}: {message}")


def describe(value: Any) -> str:
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return f"{type(value).__name__} {value!r}"


def build(cls: type[T], data: Any, path: tuple[str, ...], src: Source) -> T:
    """Build dataclass `cls` from a TOML table, checking keys and types."""
    if not isinstance(data, dict):
        raise src.error(path, f"expected a table, found {type(data).__name__}")
    schema: type = cls
    own, inline = _keys(schema)
    _check_known(data, set(own) | {key for tp in inline.values() for key in _keys(tp)[0]}, path, src)
    values = {}
    for name, tp in own.items():
        f = next(f for f in fields(schema) if f.name == name)
        if name in data:
            values[name] = _convert(tp, data[name], (*path, name), src, optional=f.default is None)
        elif f.default is MISSING and f.default_factory is MISSING:
            raise src.error(path, f"missing key {name!r}")
    for name, tp in inline.items():
        values[name] = build(tp, {k: v for k, v in data.items() if k in _keys(tp)[0]}, path, src)
    return _construct(cls, values, path, src)


def _check_known(data: dict[str, Any], known: set[str], path: tuple[str, ...], src: Source) -> None:
    for key in data:
        if key not in known:
            close = difflib.get_close_matches(key, sorted(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f"; expected one of {', '.join(sorted(known))}"
            raise src.error((*path, key), f"unknown key {key!r}{hint}")


def _settings_module() -> types.ModuleType:
    from controller import settings  # here, not on import: starting the CLI imports no numpy

    return settings


@functools.cache
def _keys(cls: type) -> tuple[dict[str, Any], dict[str, type]]:
    """The keys of `cls` in a file, name -> type: its own, and the dataclasses whose keys it inlines."""
    settings = _settings_module()
    table = getattr(cls, "TOML_TYPES", None)
    if table is not None:
        return dict(table), {}
    hints = typing.get_type_hints(cls, localns=vars(settings))  # the schema names the settings classes
    own = {f.name: hints[f.name] for f in fields(cls) if not f.metadata.keys() & {"inline", "filled_by_loader"}}
    inline = {f.name: hints[f.name] for f in fields(cls) if f.metadata.get("inline")}
    return own, inline


def _construct(cls: type[T], values: dict[str, Any], path: tuple[str, ...], src: Source) -> T:
    """`cls(**values)`, a settings class's own check failing at the key it names."""
    schema: type = cls
    try:
        return cls(**values)
    except _settings_module().SettingsError as exc:
        message = str(exc)
        lead = re.match(r"([A-Za-z_]\w*)((?:(?:, | < )[A-Za-z_]\w*)*)(: )?", message)  # "n_min: expected ..."
        names = [lead.group(1), *re.findall(r"\w+", lead.group(2))] if lead else [""]
        # of "u_min, u_max: ...", the one given on the command line, else the first
        name = next((n for n in names if ".".join((*path, n)) in src.lines.overridden), names[0])
        if name in {f.name for f in fields(schema)}:
            path = (*path, name)
        if lead and lead.group(3) and not lead.group(2) and path and name == path[-1]:
            message = message[lead.end() :]
        raise src.error(path, message) from None


def _convert(tp: Any, value: Any, path: tuple[str, ...], src: Source, *, optional: bool = False) -> Any:
    if optional and isinstance(value, list) and not value and tp != _settings_module().ARRAY:
        return None  # `[]` is None where None is the default (TOML has no null): `--set n_min_moving=[]`
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(tp) if a is not type(None)]
        return _convert(options[0], value, path, src)
    if isinstance(tp, type) and hasattr(tp, "__dataclass_fields__"):
        return build(tp, value, path, src)
    if tp == _settings_module().ARRAY:
        return _array(value, path, src, optional=optional)
    if typing.get_origin(tp) is list:
        (item_tp,) = typing.get_args(tp)
        if not isinstance(value, list):
            raise src.error(path, f"expected a list, found {describe(value)}")
        return [_convert(item_tp, v, (*path, str(i)), src) for i, v in enumerate(value)]
    if typing.get_origin(tp) is dict:
        if not isinstance(value, dict):
            raise src.error(path, f"expected a table, found {describe(value)}")
        return dict(value)
    return _scalar(tp, value, path, src)


def _scalar(tp: Any, value: Any, path: tuple[str, ...], src: Source) -> Any:
    if tp is float:
        if not _is_number(value):
            raise src.error(path, f"expected a number, found {describe(value)}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise src.error(path, f"expected an integer, found {describe(value)}")
        return value
    if tp is bool or tp is str:
        if not isinstance(value, tp):
            raise src.error(path, f"expected {'true or false' if tp is bool else 'a string'}, found {describe(value)}")
        return value
    raise TypeError(f"unsupported schema type {getattr(tp, '__name__', tp)} at {src.where(path)}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _array(value: Any, path: tuple[str, ...], src: Source, *, optional: bool) -> Any:
    """A number as float, a list as a tuple of floats, a matrix as a tuple of row tuples (immutable,
    and their repr is exact: a session tells settings apart by it). `[]` is None where None is the
    default (TOML has no null)."""
    if _is_number(value):
        return float(value)
    if value == [] and optional:
        return None
    if _numbers(value):
        return tuple(float(v) for v in value)
    if isinstance(value, list) and value and all(_numbers(row) for row in value) and len(set(map(len, value))) == 1:
        return tuple(tuple(float(v) for v in row) for row in value)
    message = "expected a number, a list of numbers or a matrix (rows of equal length)"
    raise src.error(path, f"{message}, found {describe(value)}")


def _numbers(value: Any) -> bool:
    """A non-empty list of numbers."""
    return isinstance(value, list) and bool(value) and all(_is_number(v) for v in value)
