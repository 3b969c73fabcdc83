"""Small file helpers of the command line: parameter CSVs and atomic writes."""

from __future__ import annotations

import contextlib
import csv
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sosbox.core.box import FloatArray
from sosbox.errors import ConfigError, DataError

__all__ = ["check_writable", "read_parameters", "write_atomically"]


def read_parameters(path: str | Path, names: Sequence[str]) -> FloatArray:
    """The ``(N, p)`` parameter rows of a CSV whose header names ``names`` (any order).

    Other columns are ignored.  Every error names the file and the line (the
    header is line 1).
    """
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise DataError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{p}: cannot read ({exc})") from None
    if not rows:
        raise DataError(f"{p}: the file is empty (a header row is needed)")
    header = [h.strip() for h in rows[0]]
    repeated = sorted({h for h in header if h and header.count(h) > 1})
    if repeated:
        raise DataError(f"{p}, line 1: column {repeated[0]} appears more than once")
    missing = [n for n in names if n not in header]
    if missing:
        raise DataError(
            f"{p}: missing column {missing[0]} (the family's parameters: {', '.join(names)}; "
            f"found: {', '.join(header) or 'none'})"
        )
    index = [header.index(n) for n in names]
    values = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise DataError(f"{p}, line {line}: {len(row)} fields, the header has {len(header)}")
        out = []
        for name, k in zip(names, index, strict=True):
            try:
                v = float(row[k])
            except ValueError:
                raise DataError(f"{p}, line {line}: {name} {row[k]!r} is not a number") from None
            if not math.isfinite(v):
                raise DataError(f"{p}, line {line}: {name} is {row[k]!r}, not a finite number")
            out.append(v)
        values.append(out)
    if not values:
        raise DataError(f"{p}: no measurements (only a header row)")
    return np.asarray(values, dtype=np.float64)


def check_writable(path: str | Path, flag: str) -> None:
    """Refuse, before any work, an output path that cannot be written."""
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"{flag}: {target} is a directory, not a file")
    parent = target.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag}: cannot write {target} ({parent} is not a writable directory)")


def write_atomically(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``."""
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"{target} is a directory, not a file")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise ConfigError(f"{target}: cannot write ({exc.strerror or exc})") from None
    try:
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(fd, 0o666 & ~mask)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(name, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(name)
        raise
