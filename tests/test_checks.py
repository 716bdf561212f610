"""The small shared helpers: argument checks, their message text, and the CSV writer."""

from __future__ import annotations

import csv
import io
import math
from fractions import Fraction

import numpy as np
import pytest

from hrc_asp.checks import (
    check_flag,
    check_integer,
    check_number,
    check_seconds,
    choices_text,
    is_flag,
    is_integer,
    is_number,
    one_line,
    shorten,
    show_value,
)
from hrc_asp.errors import ConfigurationError
from hrc_asp.output import csv_text, write_csv


def test_an_integer_is_never_a_bool():
    assert is_integer(3) and is_integer(-2) and not is_integer(True) and not is_integer(False)
    assert not is_integer(np.int64(3)) and is_integer(np.int64(3), numpy=True)
    assert not is_integer(np.bool_(True), numpy=True) and not is_integer(3.0, numpy=True)


def test_a_number_is_an_int_or_a_float_never_a_bool():
    assert is_number(3) and is_number(2.5) and is_number(np.float64(2.5))  # a float subclass
    assert not is_number(True) and not is_number("1") and not is_number(None)
    assert not is_number(np.float32(2.5)) and is_number(np.float32(2.5), numpy=True)
    assert is_number(Fraction(1, 2), numpy=True) and not is_number(np.bool_(True), numpy=True)


def test_a_flag_is_a_bool():
    assert is_flag(True) and not is_flag(1) and not is_flag(np.bool_(True))
    assert is_flag(np.bool_(True), numpy=True)
    assert check_flag(False, "log") is False
    assert check_flag(np.bool_(True), "log", numpy=True) is True  # a Python bool
    with pytest.raises(ConfigurationError, match=r"^log must be true or false, got 1$"):
        check_flag(1, "log")
    with pytest.raises(ConfigurationError, match=r"^log must be true or false"):
        check_flag(np.bool_(True), "log")


@pytest.mark.parametrize(("low", "high", "bad", "message"), [
    (None, None, "3", "n must be an integer, got '3'"),
    (0, None, -1, "n must be a non-negative integer, got -1"),
    (1, None, True, "n must be a positive integer, got True"),
    (5, None, 4, "n must be an integer >= 5, got 4"),
    (0, 9, 10, "n must be an integer from 0 to 9, got 10"),
    (None, 9, 10, "n must be an integer <= 9, got 10"),
])
def test_check_integer_names_the_value_and_its_range(low, high, bad, message):
    assert check_integer(5, "n", low, high) == 5
    with pytest.raises(ConfigurationError, match=f"^{message}$"):
        check_integer(bad, "n", low, high)


def test_check_integer_returns_a_python_int_and_takes_its_own_words():
    value = check_integer(np.int32(7), "seed", 0, numpy=True)
    assert value == 7 and type(value) is int
    with pytest.raises(ConfigurationError, match=r"^m must be a positive number of bytes, got 0$"):
        check_integer(0, "m", 1, what="a positive number of bytes")


def test_check_number_refuses_what_is_not_a_finite_number_in_range():
    assert check_number(2, "x") == 2.0 and type(check_number(2, "x")) is float
    assert check_number(np.float32(0.5), "x", 0, numpy=True) == 0.5
    for bad in (math.nan, math.inf, True, "1", 10**400, np.float32(0.5)):
        with pytest.raises(ConfigurationError, match=r"^x must be a finite number, got "):
            check_number(bad, "x")
    with pytest.raises(ConfigurationError, match=r"^x must be a finite number from 0 to 1, got 2$"):
        check_number(2, "x", 0, 1)
    with pytest.raises(ConfigurationError, match=r"^x must be small, got -1$"):
        check_number(-1, "x", 0, what="small")


@pytest.mark.parametrize("bad", [0, -1.0, 1e7, 1e20, True, "60", math.inf, math.nan])
def test_check_seconds_says_the_range_it_must_be_in(bad):
    with pytest.raises(ConfigurationError, match=r"^time_limit must be a positive number of "
                       r"seconds below 10,000,000 \(about 116 days\), got "):
        check_seconds(bad, "time_limit")


def test_check_seconds_returns_a_float():
    assert check_seconds(60, "t") == 60.0 and type(check_seconds(60, "t")) is float
    assert check_seconds(9_999_999.5, "t") == 9_999_999.5


def test_message_text():
    assert shorten("abc") == "abc" and shorten("x" * 41) == "x" * 37 + "..."
    assert show_value("abc") == "'abc' (str)" and show_value(True) == "True (bool)"
    assert show_value(12) == "12" and show_value(0.1) == "0.1"
    assert show_value(10**30) == "a 31-digit number"
    assert show_value(list(range(100))).endswith("... (list)")
    assert one_line(ValueError("first\nsecond")) == "first" and one_line(KeyError()) == "KeyError"
    assert choices_text(["a"]) == "'a'" and choices_text(["a", "b", "c"]) == "'a', 'b' or 'c'"


def test_csv_text_is_what_the_csv_module_writes():
    rows = [[1, 0.1, "a,b"], {"n": 2, "x": math.nan}]
    expected = io.StringIO()
    writer = csv.DictWriter(expected, fieldnames=["n", "x", "text"], lineterminator="\n")
    writer.writeheader()
    writer.writerow({"n": 1, "x": 0.1, "text": "a,b"})
    writer.writerow({"n": 2, "x": math.nan})
    assert csv_text(["n", "x", "text"], rows) == expected.getvalue()
    with pytest.raises(ValueError, match="not a column: y"):
        csv_text(["n"], [{"n": 1, "y": 2}])


def test_write_csv_writes_the_text_atomically(tmp_path):
    path = tmp_path / "sub" / "t.csv"
    text = write_csv(path, ["a", "b"], [[1, 2], [3, 4]])
    assert path.read_text() == text == "a,b\n1,2\n3,4\n"
    with pytest.raises(ValueError):  # a bad row: the old file stays, no temporary is left
        write_csv(path, ["a"], [{"z": 1}])
    assert path.read_text() == text and [p.name for p in path.parent.iterdir()] == ["t.csv"]
