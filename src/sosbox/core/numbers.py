"""One vocabulary for the numbers users give: strict parsing of text, then range checks.

Text (CSV fields, command-line values) goes through :func:`parse_float` and
:func:`parse_int`, which accept plain ASCII decimal notation only: Python's
``float`` and ``int`` also take digit separators (``float("1_3")`` is 13.0)
and non-ASCII digits, which no data file or flag should mean.  ``inf`` and
``nan`` are parsed, so that :func:`finite` can name them.

Values (parsed text, TOML, Python arguments) are checked by :func:`real`,
:func:`finite`, :func:`positive`, :func:`non_negative`, :func:`normal` and
:func:`in_range`; each error names ``what`` was checked.  A *normal* float is
zero or at least :data:`MIN_NORMAL` in magnitude: a subnormal one has lost
significant bits, and no length, bound, scale or size can be one.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable
from typing import Any

from sosbox.errors import ConfigError, SosboxError

__all__ = [
    "MIN_NORMAL",
    "SUBNORMAL",
    "finite",
    "in_range",
    "non_negative",
    "normal",
    "parse_float",
    "parse_int",
    "positive",
    "real",
    "syntax_note",
]

#: The smallest positive normal double, about 2.2e-308.
MIN_NORMAL = sys.float_info.min
#: Why a subnormal value is refused (ends the messages of :func:`normal`).
SUBNORMAL = f"subnormal: nonzero but below {MIN_NORMAL:.4g}, a double without full precision"

_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_SPECIAL = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
_INTEGER = re.compile(r"[+-]?[0-9]+")

#: An error class taking one message (ConfigError, DataError, ...).
ErrorType = type[SosboxError]


def syntax_note(text: str) -> str:
    """Why Python would read ``text`` as a number that sosbox refuses: ``" (...)"`` or ``""``."""
    if "_" in text:
        return " (digit separators '_' are not accepted)"
    if not text.isascii():
        return " (only ASCII digits are accepted)"
    return ""


def parse_float(text: str) -> float:
    """``text`` (surrounding whitespace aside) in decimal notation, or ``inf``/``nan``, as a float.

    Raises
    ------
    ValueError
        Anything else, ``1_3`` and non-ASCII digits included (the message
        says so, see :func:`syntax_note`).
    """
    stripped = text.strip()
    if not (_DECIMAL.fullmatch(stripped) or _SPECIAL.fullmatch(stripped)):
        raise ValueError(f"{text!r} is not a number{syntax_note(text)}")
    return float(stripped)


def parse_int(text: str) -> int:
    """``text`` (surrounding whitespace aside) as a decimal integer; ValueError otherwise."""
    stripped = text.strip()
    if not _INTEGER.fullmatch(stripped):
        raise ValueError(f"{text!r} is not an integer{syntax_note(text)}")
    return int(stripped)


def real(value: object) -> float | None:
    """``value`` as a float if it is a finite real number (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def finite(
    value: object, what: str, wanted: str = "a finite number", error: ErrorType = ConfigError
) -> float:
    """``value`` as a float; ``error("{what} must be {wanted}, got {value!r}")`` unless finite."""
    number = real(value)
    if number is None:
        raise error(f"{what} must be {wanted}, got {value!r}")
    return number


def normal(value: float, what: str, error: ErrorType = ConfigError) -> float:
    """``value`` unless it is subnormal: ``error("{what} {value!r} is subnormal: ...")``."""
    if value != 0.0 and abs(value) < MIN_NORMAL:
        raise error(f"{what} {value!r} is {SUBNORMAL}")
    return value


def _bounded(
    value: object,
    what: str,
    ok: Callable[[float], bool],
    bound: str,
    wanted: str,
    shown: Callable[[Any], str],
    is_normal: bool,
    error: ErrorType,
) -> float:
    number = finite(value, what, wanted, error)
    if not ok(number):
        raise error(f"{what} must be {bound}, got {shown(value)}")
    return normal(number, what, error) if is_normal else number


def positive(
    value: object,
    what: str,
    *,
    wanted: str = "a finite number",
    bound: str = "> 0",
    shown: Callable[[Any], str] = repr,
    is_normal: bool = False,
    error: ErrorType = ConfigError,
) -> float:
    """``value`` as a float if finite and ``> 0`` (and normal, with ``is_normal``).

    Not a finite number: ``"{what} must be {wanted}, got {value!r}"``; not
    above zero: ``"{what} must be {bound}, got {shown(value)}"``; subnormal:
    as :func:`normal`.
    """
    return _bounded(value, what, lambda v: v > 0.0, bound, wanted, shown, is_normal, error)


def non_negative(
    value: object,
    what: str,
    *,
    wanted: str = "a finite number",
    bound: str = ">= 0",
    shown: Callable[[Any], str] = repr,
    is_normal: bool = False,
    error: ErrorType = ConfigError,
) -> float:
    """As :func:`positive`, for ``>= 0``."""
    return _bounded(value, what, lambda v: v >= 0.0, bound, wanted, shown, is_normal, error)


def in_range(
    value: object,
    what: str,
    lo: float,
    hi: float,
    *,
    closed: str = "[]",
    wanted: str = "a finite number",
    shown: Callable[[Any], str] = repr,
    error: ErrorType = ConfigError,
) -> float:
    """``value`` as a float if finite and within ``lo``, ``hi`` (``closed``: ``"[)"`` etc.).

    Outside: ``"{what} must be in [lo, hi), got {shown(value)}"`` (brackets as ``closed``).
    """
    left, right = closed[0], closed[-1]

    def ok(v: float) -> bool:
        above = v >= lo if left == "[" else v > lo
        below = v <= hi if right == "]" else v < hi
        return above and below

    bound = f"in {left}{lo:g}, {hi:g}{right}"
    return _bounded(value, what, ok, bound, wanted, shown, False, error)
