"""The one reader of command-line values and the one TOML writer: values read back as written."""

from __future__ import annotations

import datetime as dt
import math
import tomllib

import numpy as np
import pytest

from cosim.tomlio import dumps_key, dumps_value, parse_list, parse_value, split_list


@pytest.mark.parametrize(
    "text, value",
    [
        ("5.5", 5.5),
        (" 5 ", 5),
        ("-1e-6", -1e-6),
        ("1_000", 1000),
        ("true", True),
        ('"a, b"', "a, b"),
        ("'C:\\temp'", "C:\\temp"),
        ("[1, 2.5]", [1, 2.5]),
        ("{ a = 1, b = 'x' }", {"a": 1, "b": "x"}),
        ("1979-05-27", dt.date(1979, 5, 27)),
        ("off", "off"),  # bare words are strings
        ("physical friction", "physical friction"),
        ("a, b", "a, b"),  # one value: commas are only split in lists
        ("1,2", "1,2"),
        ("True", "True"),  # not TOML's true: a word
        ("", ""),
        ("1\nw = 2", "1\nw = 2"),  # a document, not a value
    ],
)
def test_a_value_is_toml_else_a_bare_word(text, value):
    assert parse_value(text) == value
    assert type(parse_value(text)) is type(value)


@pytest.mark.parametrize(
    "text, parts",
    [
        ("4.5,5,5.5", ["4.5", "5", "5.5"]),
        ("off, paper", ["off", "paper"]),
        ('"x,y","x,z"', ['"x,y"', '"x,z"']),
        ("'a,b',c", ["'a,b'", "c"]),
        ('"say \\"hi, there\\"",b', ['"say \\"hi, there\\""', "b"]),
        ("'a\\',b", ["'a\\'", "b"]),  # no escapes in a literal string: the backslash is a character
        ("[1, 2], [3, [4, 5]]", ["[1, 2]", "[3, [4, 5]]"]),
        ("{a = 1, b = 2},{a = 3}", ["{a = 1, b = 2}", "{a = 3}"]),
        ("1, 2,", ["1", "2"]),  # a trailing comma, as TOML arrays allow
        ("a,,b", ["a", "", "b"]),
        ("single", ["single"]),
        ("", [""]),
    ],
)
def test_lists_split_on_commas_outside_strings_and_brackets(text, parts):
    assert split_list(text) == parts


def test_a_list_reads_each_part_like_one_value():
    assert parse_list('"x,y","x,z"') == ["x,y", "x,z"]
    assert parse_list('off, "a,b", 2, [1, 2], 1e-6') == ["off", "a,b", 2, [1, 2], 1e-6]
    # where the whole list is valid TOML, it reads as that TOML array
    text = '1, 2.5, "x", true, [3], {a = 4}'
    assert parse_list(text) == tomllib.loads(f"v = [{text}]")["v"]


@pytest.mark.parametrize(
    "value, text",
    [
        (True, "true"),
        (3, "3"),
        (0.1, "0.1"),
        (1 / 3, "0.3333333333333333"),
        (-2.5e-300, "-2.5e-300"),
        (math.inf, "inf"),
        (-math.inf, "-inf"),
        ("off", '"off"'),
        ('a "b"\\c\n', '"a \\"b\\"\\\\c\\n"'),
        ([1, [2.0, "x"]], '[1, [2.0, "x"]]'),
        ({"a": 1, "b c": [True]}, '{a = 1, "b c" = [true]}'),
        (dt.date(2026, 12, 15), "2026-12-15"),
        (np.float64(0.25), "0.25"),
        (np.int64(7), "7"),
        (np.bool_(False), "false"),
        (np.array([[1.0, 2.0]]), "[[1.0, 2.0]]"),
    ],
)
def test_the_writer_writes_toml(value, text):
    assert dumps_value(value) == text


@pytest.mark.parametrize(
    "value",
    [
        0.1 + 0.2,
        5e-324,
        1.7976931348623157e308,
        -0.0,
        12345678901234567890,
        "tab\tand del\x7f and bell\x07, é and 😀",
        [[1.8311, -0.8311], [1.0, 0.0]],
        {"nested": {"x": [1, 2]}, "list of tables": [{"a": 1}]},
        dt.datetime(2026, 12, 15, 10, 26, 20, tzinfo=dt.UTC),
        dt.time(7, 32),
    ],
)
def test_what_is_written_reads_back_exactly(value):
    assert tomllib.loads(f"v = {dumps_value(value)}")["v"] == value
    assert parse_value(dumps_value(value)) == value


def test_nan_reads_back_as_nan():
    assert math.isnan(tomllib.loads(f"v = {dumps_value(math.nan)}")["v"])


def test_keys_are_bare_when_they_can_be():
    assert dumps_key("friction_model") == "friction_model"
    assert dumps_key("by-kind") == "by-kind"
    assert dumps_key("a.b") == '"a.b"'
    assert dumps_key("") == '""'
    assert dumps_key("é") == '"é"'


def test_what_toml_cannot_hold_is_refused():
    with pytest.raises(TypeError, match="cannot write None as a TOML value"):
        dumps_value(None)
    with pytest.raises(TypeError, match="cannot write"):
        dumps_value(object())
