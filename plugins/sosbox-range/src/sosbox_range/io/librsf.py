"""Whitespace-separated text logs: the libRSF line parser and format detection.

A libRSF text file (the format of TU Chemnitz's libRSF and its data sets,
e.g. M3500) holds one measurement a line, its type word first::

    range2 t mean cov module_x module_y module_id ...
    odom2  t vx vy turn_rate cov_vx cov_vy cov_turn_rate
    point2 t x y 0 0 0 0
    angle  t angle cov

:func:`read_librsf` reads the types asked for in one pass over the file.
Blank lines and lines starting with ``#`` are skipped; a line of another type
word (libRSF files mix many sensors) is skipped too, but a line whose first
word is not a type word (a letter, then letters, digits or ``_``) is refused.
Fields after the ones read (covariances, padding) are ignored.

:func:`read_words` splits any whitespace text file (GTSAM's examples/Data
logs too) into words, and :func:`detect_format` tells a CSV file, a libRSF
log and a GTSAM log apart from their first line.  Every problem raises
:class:`~sosbox.plugin_api.DataError` with one line naming the file and line.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError, parse_number

__all__ = [
    "LIBRSF_FIELDS",
    "LibrsfRecords",
    "detect_format",
    "read_librsf",
    "read_words",
]

FloatArray = NDArray[np.float64]

#: The fields read after the type word of each libRSF type (``id`` is text).
LIBRSF_FIELDS: dict[str, tuple[str, ...]] = {
    "range2": ("t", "range", "cov", "x", "y", "id"),
    "odom2": ("t", "vx", "vy", "turn_rate"),
    "point2": ("t", "x", "y"),
    "angle": ("t", "angle"),
}
_TEXT = frozenset({"id"})
_TYPE_WORD = re.compile(r"[A-Za-z][A-Za-z0-9_]*")

#: A text file as words: ``(line, words)`` of each non-blank, non-comment line.
Words = list[tuple[int, list[str]]]


def read_words(path: str | Path) -> Words:
    """The words of each non-blank line of a UTF-8 text file not starting with ``#``.

    Raises
    ------
    DataError
        Missing, unreadable, non-UTF-8 or binary file, or a file without any line.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"{p}: is a directory, not a text file") from None
    except UnicodeDecodeError:
        raise DataError(f"{p}: not a text (UTF-8) file") from None
    except OSError as exc:
        raise DataError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if "\x00" in text:
        raise DataError(f"{p}: not a text file (it contains NUL bytes)")
    rows = [
        (n, line.split())
        for n, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not rows:
        raise DataError(f"{p}: the file is empty")
    return rows


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def detect_format(path: str | Path, formats: Mapping[str, str], gtsam_columns: int) -> str:
    """The format of ``path`` among ``formats`` (name -> description), from its first line.

    A line with a comma is ``csv`` (its reader checks the header); one starting
    with a type word is ``librsf``; ``gtsam_columns`` numbers are ``gtsam``.

    Raises
    ------
    DataError
        An empty file, or a first line none of the ``formats`` fits (the
        message lists them).
    """
    p = Path(path)
    line, words = read_words(p)[0]
    first = " ".join(words)
    if "," in first and "csv" in formats:
        return "csv"
    if _TYPE_WORD.fullmatch(words[0]) and "librsf" in formats:
        return "librsf"
    if len(words) == gtsam_columns and all(map(_is_number, words)) and "gtsam" in formats:
        return "gtsam"
    listed = "; ".join(f"{name}: {what}" for name, what in formats.items())
    shown = first if len(first) <= 40 else first[:37] + "..."
    raise DataError(f"{p}, line {line}: cannot tell the format of {shown!r} (formats: {listed})")


@dataclass(frozen=True)
class LibrsfRecords:
    """The lines of one libRSF type: their line numbers and fields, in file order.

    ``numbers`` maps a number field to its ``(n,)`` values, ``texts`` a text
    field (``id``) to its words.
    """

    type: str
    lines: list[int]
    numbers: dict[str, FloatArray]
    texts: dict[str, list[str]]

    def __len__(self) -> int:
        return len(self.lines)


def read_librsf(path: str | Path, types: Collection[str]) -> dict[str, LibrsfRecords]:
    """The lines of each of ``types`` (keys of :data:`LIBRSF_FIELDS`) of a libRSF file.

    Raises
    ------
    DataError
        As :func:`read_words`, a first word that is not a type word, a line of
        a type read with too few fields, or a field that is not a finite number.
    """
    p = Path(path)
    fields = {k: LIBRSF_FIELDS[k] for k in types}
    lines: dict[str, list[int]] = {k: [] for k in fields}
    values: dict[str, dict[str, list[float | str]]] = {
        k: {f: [] for f in names} for k, names in fields.items()
    }
    for line, words in read_words(p):
        kind = words[0]
        if not _TYPE_WORD.fullmatch(kind):
            raise DataError(
                f"{p}, line {line}: {kind!r} is not a libRSF type word "
                "(a line starts with its type, e.g. range2, odom2, point2)"
            )
        names = fields.get(kind)
        if names is None:
            continue
        if len(words) - 1 < len(names):
            raise DataError(
                f"{p}, line {line}: {kind} needs {len(names)} fields after its type "
                f"({' '.join(names)}), found {len(words) - 1}"
            )
        lines[kind].append(line)
        for name, word in zip(names, words[1:], strict=False):
            column = values[kind][name]
            column.append(word if name in _TEXT else parse_number(p, line, f"{kind} {name}", word))
    return {k: _records(k, lines[k], values[k]) for k in fields}


def _records(
    kind: str, lines: list[int], values: Mapping[str, Sequence[float | str]]
) -> LibrsfRecords:
    numbers = {n: np.asarray(v, dtype=np.float64) for n, v in values.items() if n not in _TEXT}
    texts = {n: [str(w) for w in v] for n, v in values.items() if n in _TEXT}
    return LibrsfRecords(kind, lines, numbers, texts)
