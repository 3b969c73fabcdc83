"""The number vocabulary: strict text parsing and the range checks every reader shares."""

from __future__ import annotations

import argparse
import math

import pytest

from sosbox.cli.search_flags import float_flag, int_flag
from sosbox.core.numbers import (
    MIN_NORMAL,
    finite,
    in_range,
    non_negative,
    normal,
    parse_float,
    parse_int,
    positive,
    real,
)
from sosbox.core.settings import Settings
from sosbox.errors import ConfigError, DataError

#: Decimal notation, as written in CSV files and on command lines.
PLAIN = ["0", "-0", "+1", "13", "1.", ".5", "-1.5e3", "2E-7", " 4.25 ", "1e308", "5e-324"]
#: Text Python's float() reads as a number, that no data file or flag should mean.
PYTHON_ONLY = ["1_3", "1_000.5", "1e1_0", "\u0661\u0662", "\uff13", "\u0663.5"]
#: Text nobody reads as a number.
NOT_NUMBERS = ["", " ", "1.2.3", "0x10", "1e", "e5", "--1", "1,5", "inf1", "one", "1 2"]


@pytest.mark.parametrize("text", PLAIN)
def test_decimal_notation_reads_as_python_reads_it(text: str) -> None:
    assert parse_float(text) == float(text)
    assert math.copysign(1.0, parse_float(text)) == math.copysign(1.0, float(text))


@pytest.mark.parametrize("text", ["inf", "-Infinity", "NaN", "+nan"])
def test_inf_and_nan_parse_so_that_finite_can_name_them(text: str) -> None:
    value = parse_float(text)
    assert not math.isfinite(value)
    with pytest.raises(ConfigError, match=rf"^x must be a finite number, got {value!r}$"):
        finite(value, "x")


@pytest.mark.parametrize("text", PYTHON_ONLY)
def test_what_only_python_reads_is_refused_with_the_reason(text: str) -> None:
    float(text)  # Python accepts it ...
    with pytest.raises(ValueError, match=r"is not a number \((digit separators|only ASCII)"):
        parse_float(text)  # ... sosbox does not


@pytest.mark.parametrize("text", NOT_NUMBERS)
def test_non_numbers_are_refused(text: str) -> None:
    with pytest.raises(ValueError, match="is not a number"):
        parse_float(text)


def test_integers_are_digits_only() -> None:
    assert [parse_int(t) for t in ("0", "-3", "+12", " 7 ")] == [0, -3, 12, 7]
    assert int("1_000") == 1000
    for text in ("1_000", "1.0", "1e3", "\u0661", ""):
        with pytest.raises(ValueError, match="is not an integer"):
            parse_int(text)


def test_the_flag_types_keep_argparse_s_message_and_add_the_reason() -> None:
    assert float_flag("-2.5") == -2.5 and int_flag("12") == 12
    with pytest.raises(argparse.ArgumentTypeError, match=r"^invalid float value: 'five'$"):
        float_flag("five")
    with pytest.raises(argparse.ArgumentTypeError, match=r"^invalid int value: '1_0' \(digit"):
        int_flag("1_0")


def test_real_numbers_are_ints_and_floats_not_bools_nor_text() -> None:
    assert [real(v) for v in (3, -2.5, 0)] == [3.0, -2.5, 0.0]
    assert [real(v) for v in (True, "1", None, math.inf, math.nan, [1])] == [None] * 6


def test_normal_refuses_subnormal_values_only() -> None:
    tiniest = 5e-324
    assert MIN_NORMAL == 2.0**-1022
    for value in (0.0, -0.0, MIN_NORMAL, -MIN_NORMAL, 1.0, 1e308):
        assert normal(value, "v") == value
    for value in (tiniest, -tiniest, MIN_NORMAL / 2, math.nextafter(MIN_NORMAL, 0.0)):
        with pytest.raises(DataError, match=rf"^v {value!r} is subnormal: nonzero but below"):
            normal(value, "v", DataError)


def test_bounds_name_what_was_checked_and_keep_the_messages() -> None:
    assert positive(2, "w") == 2.0 and non_negative(0, "e") == 0.0
    with pytest.raises(ConfigError, match=r"^w must be > 0, got 0$"):
        positive(0, "w")
    with pytest.raises(ConfigError, match=r"^w must be a finite number, got 'big'$"):
        positive("big", "w")
    with pytest.raises(ConfigError, match=r"^e must be >= 0, got -1$"):
        non_negative(-1, "e")
    with pytest.raises(ConfigError, match=r"^s 1e-310 is subnormal"):
        positive(1e-310, "s", is_normal=True)
    assert in_range(0.0, "f", 0.0, 1.0, closed="[)") == 0.0
    with pytest.raises(ConfigError, match=r"^f must be in \[0, 1\), got 1$"):
        in_range(1, "f", 0.0, 1.0, closed="[)")
    with pytest.raises(ConfigError, match=r"^f must be in \(0, 1\], got 0$"):
        in_range(0, "f", 0.0, 1.0, closed="(]")


@pytest.mark.parametrize(
    ("setting", "value", "message"),
    [
        ("min_size", 0, "min_size must be > 0, got 0"),
        ("min_size", "small", "min_size must be a finite number, got 'small'"),
        ("min_size", 1e-310, "min_size 1e-310 is subnormal"),
        ("outlier_fraction", 1.5, "outlier_fraction must be in [0, 1), got 1.5"),
        ("time_budget", -1, "time_budget must be > 0 seconds, got -1"),
        ("time_budget", 1e-320, "time_budget 1e-320 is subnormal"),
        ("min_width", [0.5, -1], "min_width[1] must be > 0 (or none), got -1"),
        ("min_width", [5e-324, None], "min_width[0] 5e-324 is subnormal"),
    ],
)
def test_settings_speak_the_vocabulary(setting: str, value: object, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        Settings().updated({setting: value})
    assert str(info.value).startswith(message)
