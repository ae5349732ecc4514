"""TOML values on the command line and in the files the project writes: the one reader of a
`key=value` value and the one writer.

Reading: a value is TOML syntax (`5.5`, `"a, b"`, `[1, 2]`, `{ a = 1 }`, `true`), else a bare word,
taken as the string it is (`off`). A list of values, as in `--vary key=v1,v2,...`, is split on the
commas outside quotes, brackets and braces, each part read like one value:

    parse_value("off") == "off";  parse_value("[1, 2]") == [1, 2]
    parse_list('"x,y", "x,z", off') == ["x,y", "x,z", "off"]

Writing: Python's standard library reads TOML but does not write it, and the few value types the
project writes do not justify a dependency. `dumps_value` writes floats with `repr`, so that they
read back exactly.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import re
import tomllib
from typing import Any

__all__ = ["loads_value", "parse_value", "split_list", "parse_list", "dumps_value", "dumps_key"]

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_CLOSING = {"[": "]", "{": "}"}


def loads_value(text: str) -> Any:
    """The TOML value written as `text`; a ValueError (tomllib.TOMLDecodeError) when it is none."""
    data = tomllib.loads(f"v = {text}")
    if data.keys() != {"v"}:  # `1\nw = 2` is a document, not a value
        raise tomllib.TOMLDecodeError(f"not one TOML value: {text!r}")
    return data["v"]


def parse_value(text: str) -> Any:
    """`text` (stripped) as a TOML value, or else as a bare word: the string itself."""
    text = text.strip()
    try:
        return loads_value(text)
    except ValueError:
        return text


def split_list(text: str) -> list[str]:
    """The comma-separated parts of `text` (stripped), splitting only outside strings, arrays and
    inline tables. A trailing comma ends the list, as in a TOML array."""
    parts, start, quote, closing = [], 0, "", []
    i = 0
    while i < len(text):
        char = text[i]
        if quote:
            if char == "\\" and quote == '"':
                i += 1  # an escaped character of a basic string, such as \"
            elif char == quote:
                quote = ""
        elif char in "\"'":
            quote = char
        elif char in _CLOSING:
            closing.append(_CLOSING[char])
        elif closing and char == closing[-1]:
            closing.pop()
        elif char == "," and not closing:
            parts.append(text[start:i].strip())
            start = i + 1
        i += 1
    last = text[start:].strip()
    if last or not parts:
        parts.append(last)
    return parts


def parse_list(text: str) -> list[Any]:
    """Each part of `split_list(text)` read with `parse_value`."""
    return [parse_value(part) for part in split_list(text)]


def dumps_value(value: Any) -> str:
    """`value` as TOML text: bools, numbers (NaN and infinities too), strings, dates and times, and
    lists and dicts of them; numpy scalars and arrays as the Python values they hold."""
    if hasattr(value, "tolist"):
        value = value.tolist()  # a numpy scalar or array
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, str):
        # JSON's escapes are TOML's (\" \\ \n \uXXXX); DEL is the one control character JSON keeps
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, (dt.date, dt.time)):  # datetime is a date
        return value.isoformat()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(dumps_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{dumps_key(str(k))} = {dumps_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {value!r} as a TOML value")


def _float(value: float) -> str:
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)


def dumps_key(key: str) -> str:
    """`key` as a TOML key: bare when it can be, else quoted."""
    return key if _BARE_KEY.fullmatch(key) else dumps_value(key)
