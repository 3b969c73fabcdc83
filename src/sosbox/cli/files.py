"""File helpers of the command line: CSV tables, output checks and atomic writes.

:func:`json_bytes` (standard JSON for an output file) lives in :mod:`sosbox.jsonio`
and is re-exported here.

Outputs are written atomically: the content goes to a hidden temporary file
``.NAME.PID.TOKEN.tmp`` beside the target, is flushed to disk (``fsync``), and
then moved into place with ``os.replace``, so a reader sees the old file or
the new one, never a partial one.  Several files that belong together (a JSON
result and its figure) are all written before any is moved into place
(:func:`write_together`).  A temporary file left by a killed run (its process
is gone, or it is older than :data:`STALE_AFTER` seconds) is removed at the
next write to the same target.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import re
import secrets
import time
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from sosbox.core.box import FloatArray
from sosbox.core.numbers import normal, parse_float, syntax_note
from sosbox.errors import ConfigError, DataError
from sosbox.jsonio import json_bytes

__all__ = [
    "STALE_AFTER",
    "FieldCheck",
    "Layout",
    "Table",
    "Writer",
    "check_distinct",
    "check_writable",
    "commit",
    "discard",
    "json_bytes",
    "parse_number",
    "prepare",
    "read_parameters",
    "read_records",
    "read_table",
    "remove_stale_temporaries",
    "write_atomically",
    "write_together",
]

#: Seconds after which a temporary file of a still-running pid counts as stale
#: (a pid can be reused; no write takes that long).
STALE_AFTER = 600.0

#: Writes the content of one output file into an open binary file.
Writer = Callable[[IO[bytes]], None]

_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)


# --- CSV records -------------------------------------------------------------


def read_records(path: str | Path) -> list[tuple[int, list[str]]]:
    """The records of a UTF-8 CSV file with the line each starts on (the header is line 1).

    Lines are split by the csv module only (``\\n``, ``\\r\\n``, ``\\r``): other
    Unicode line breaks stay inside their field, and a quoted field may span
    lines.  A UTF-8 byte order mark is skipped.

    Raises
    ------
    DataError
        Missing, unreadable, non-UTF-8 or binary file, an unclosed quote, or a
        file without any record.
    """
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise DataError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"{p}: is a directory, not a CSV file") from None
    except UnicodeDecodeError:
        raise DataError(f"{p}: not a text (UTF-8) CSV file") from None
    except OSError as exc:
        raise DataError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if "\x00" in text:
        raise DataError(f"{p}: not a text CSV file (it contains NUL bytes)")
    if not text.strip():
        raise DataError(f"{p}: the file is empty (a header row is needed)")
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    records: list[tuple[int, list[str]]] = []
    start = 1
    try:
        for row in reader:
            records.append((start, row))
            start = reader.line_num + 1
    except csv.Error as exc:
        raise DataError(f"{p}, line {start}: malformed CSV ({exc})") from None
    return records


#: Which columns :func:`read_table` reads, given the header: ``(columns, note)``.
Layout = Callable[[list[str]], tuple[Sequence[str], str]]

#: A check of one parsed field: ``check(value, text)`` is a reason to refuse it, or None.
FieldCheck = Callable[[Any, str], "str | None"]


@dataclass(frozen=True)
class Table:
    """The columns of a CSV file read by :func:`read_table`, parsed and checked.

    ``lines`` holds the line each row starts on (the header is line 1, blank
    rows are skipped); ``numbers`` maps a number column to its ``(N,)``
    values, ``texts`` a text column to its stripped fields, in row order.
    """

    path: Path
    header: list[str]
    lines: list[int]
    numbers: dict[str, FloatArray]
    texts: dict[str, list[str]]


def read_table(
    path: str | Path,
    columns: Sequence[str] | Layout,
    *,
    note: str = "",
    first_missing_only: bool = False,
    text: Collection[str] = (),
    empty: Mapping[str, str] | None = None,
    max_abs: float | None = None,
    too_large: str = "",
    normal: bool = False,
    checks: Mapping[str, FieldCheck] | None = None,
) -> Table:
    """The ``columns`` of a CSV file (other columns ignored), each field parsed and checked once.

    ``columns`` names the columns in the order they are checked on each row,
    or is a function of the stripped header giving them and the ``note`` of a
    missing one.  A column is a number (:func:`parse_number`: finite, decimal
    notation) unless it is in ``text`` (its stripped field).  Row by row and
    column by column: an empty field of a column in ``empty`` is refused with
    ``"{column} {empty[column]}"``; a number with ``|v| > max_abs`` with
    ``"{column} {text} is too large{too_large}"``; a subnormal number with
    ``normal``; and ``checks[column](value, text)``, when it gives a reason, with it.

    Raises
    ------
    DataError
        As :func:`read_records`, a repeated or missing column (a missing one
        named, only the first with ``first_missing_only``, ``note`` and the
        columns found in brackets), a row of the wrong length, or a field
        refused as above; every message names the file and, for a row, its line.
    """
    p = Path(path)
    records = read_records(p)
    header = [h.strip() for h in records[0][1]]
    repeated = sorted({h for h in header if h and header.count(h) > 1})
    if repeated:
        raise DataError(f"{p}, line 1: column {repeated[0]} appears more than once")
    names, note = (list(columns), note) if isinstance(columns, Sequence) else columns(header)
    missing = [c for c in names if c not in header]
    if missing:
        shown = missing[:1] if first_missing_only else missing
        raise DataError(
            f"{p}: missing column{'s' if len(shown) > 1 else ''} {', '.join(shown)} "
            f"({note}found: {', '.join(header) or 'none'})"
        )
    rules = _Rules(set(text), dict(empty or {}), max_abs, too_large, normal, dict(checks or {}))
    index = [(n, header.index(n)) for n in names]
    lines: list[int] = []
    values: dict[str, list[Any]] = {n: [] for n in names}
    for line, row in _table_rows(p, header, records[1:]):
        lines.append(line)
        for name, k in index:
            values[name].append(rules.field(p, line, name, row[k].strip()))
    numbers = {n: np.asarray(v, dtype=np.float64) for n, v in values.items() if n not in text}
    return Table(p, header, lines, numbers, {n: values[n] for n in names if n in text})


@dataclass(frozen=True)
class _Rules:
    """How :func:`read_table` parses and checks a field (its keyword arguments)."""

    text: set[str]
    empty: dict[str, str]
    max_abs: float | None
    too_large: str
    normal: bool
    checks: dict[str, FieldCheck]

    def field(self, path: Path, line: int, name: str, field: str) -> Any:
        """The value of ``field`` in column ``name`` of row ``line``, checked."""
        where = f"{path}, line {line}"
        if field == "" and name in self.empty:
            raise DataError(f"{where}: {name} {self.empty[name]}")
        value: Any = field
        if name not in self.text:
            value = parse_number(path, line, name, field)
            if self.max_abs is not None and abs(value) > self.max_abs:
                raise DataError(f"{where}: {name} {field} is too large{self.too_large}")
            if self.normal:
                normal(value, f"{where}: {name}", DataError)
        check = self.checks.get(name)
        reason = None if check is None else check(value, field)
        if reason is not None:
            raise DataError(f"{where}: {reason}")
        return value


def _table_rows(
    path: Path, header: list[str], records: list[tuple[int, list[str]]]
) -> Iterator[tuple[int, list[str]]]:
    for line, row in records:
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise DataError(f"{path}, line {line}: {len(row)} fields, the header has {len(header)}")
        yield line, row


def read_parameters(path: str | Path, names: Sequence[str]) -> FloatArray:
    """The ``(N, p)`` parameter rows of a CSV whose header names ``names`` (any order).

    Other columns are ignored.  Every error names the file and the line (the
    header is line 1).
    """
    note = f"the family's parameters: {', '.join(names)}; "
    table = read_table(path, names, note=note, first_missing_only=True)
    if not table.lines:
        raise DataError(f"{table.path}: no measurements (only a header row)")
    return np.column_stack([table.numbers[n] for n in names])


def parse_number(path: str | Path, line: int, name: str, text: str) -> float:
    """The finite number in column ``name`` of a CSV row; a DataError names the file and line.

    Decimal notation only (:func:`~sosbox.core.numbers.parse_float`): ``1_3``
    is refused, where Python's ``float`` would read 13.
    """
    try:
        v = parse_float(text)
    except ValueError:
        note = syntax_note(text)
        raise DataError(f"{path}, line {line}: {name} {text!r} is not a number{note}") from None
    if not math.isfinite(v):
        raise DataError(f"{path}, line {line}: {name} is {text!r}, not a finite number")
    return v


# --- output checks -----------------------------------------------------------


def _same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name one file (symlinks, hard links, ``./x`` vs ``x``)."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        pass
    try:
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError, ValueError):
        return False


def check_distinct(
    outputs: Mapping[str, str | Path | None], inputs: Mapping[str, str | Path | None]
) -> None:
    """Refuse an output that is one of the input files, or another output.

    ``outputs`` and ``inputs`` map a label (the flag, or the argument's name)
    to a path; None entries are skipped.
    """
    given_in = [(label, Path(p)) for label, p in inputs.items() if p]
    given_out = [(label, Path(p)) for label, p in outputs.items() if p]
    for k, (flag, out) in enumerate(given_out):
        for label, path in given_in:
            if _same_file(out, path):
                raise ConfigError(
                    f"{flag}: {out} is the input file {path} ({label}); "
                    "writing it would destroy the input"
                )
        for other, path in given_out[k + 1 :]:
            if _same_file(out, path):
                raise ConfigError(f"{flag} and {other} name the same file {out}")


def _probe(directory: Path, name: str) -> None:
    """Create and remove a temporary file of ours in ``directory`` (OSError if impossible)."""
    tmp = directory / _temporary_name(name)
    os.close(os.open(tmp, _CREATE, 0o600))
    os.unlink(tmp)


def check_writable(path: str | Path, flag: str) -> None:
    """Refuse, before any work, an output path that cannot be written.

    The check creates (and removes) a temporary file in the target's directory,
    or in its nearest existing ancestor when directories are still to be made:
    permission bits alone do not tell (root, read-only file systems, ``/proc``).
    """
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"{flag}: {target} is a directory, not a file")
    if target.exists() and not target.is_file():
        raise ConfigError(f"{flag}: {target} exists and is not a regular file")
    parent = target.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"{flag}: cannot write {target} ({parent} is not a directory)")
    try:
        _probe(parent, target.name)
    except OSError as exc:
        raise ConfigError(
            f"{flag}: cannot write {target} ({parent}: {exc.strerror or exc})"
        ) from None


# --- atomic writes -----------------------------------------------------------


def _temporary_name(name: str) -> str:
    return f".{name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"


def _pid_running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    if os.name != "posix":
        return True  # no harmless liveness probe: rely on the age alone
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):
        return False
    except OSError:
        return True  # e.g. EPERM: running, but not ours
    return True


def remove_stale_temporaries(path: str | Path, max_age: float = STALE_AFTER) -> list[Path]:
    """Remove the temporary files a killed writer left beside ``path``; return them.

    Only files named ``.NAME.PID.TOKEN.tmp`` (and ``.NAME.TOKEN.tmp`` of older
    versions) are considered: one whose pid no longer runs, or older than
    ``max_age`` seconds.
    """
    target = Path(path)
    pattern = re.compile(rf"\.{re.escape(target.name)}\.(?:(\d+)\.)?[A-Za-z0-9_]+\.tmp")
    removed = []
    for entry in _listing(target.parent):
        match = pattern.fullmatch(entry.name)
        if match is None or not entry.is_file(follow_symlinks=False):
            continue
        try:
            age = time.time() - entry.stat(follow_symlinks=False).st_mtime
        except OSError:
            continue
        pid = match.group(1)
        if age > max_age or (pid is not None and not _pid_running(int(pid))):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


def _listing(directory: Path) -> Iterable[os.DirEntry[str]]:
    try:
        with os.scandir(directory) as it:
            return list(it)
    except OSError:
        return []


def _cannot_write(target: Path, exc: OSError) -> ConfigError:
    return ConfigError(f"{target}: cannot write ({exc.strerror or exc})")


@contextlib.contextmanager
def _discarded_on_failure(tmp: Path, target: Path) -> Iterator[None]:
    """Remove ``tmp`` if the block fails or is interrupted; an OSError names ``target``."""
    try:
        yield
    except OSError as exc:
        discard(tmp)
        raise _cannot_write(target, exc) from None
    except BaseException:
        discard(tmp)
        raise


def prepare(path: str | Path, write: Writer) -> Path:
    """Write the content of ``path`` into a new temporary file beside it; return that file.

    The file gets the permissions ``open()`` would give (``0o666`` minus the
    umask) and is flushed to disk.  On any failure (or interrupt) it is removed.
    """
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"{target} is a directory, not a file")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _cannot_write(target, exc) from None
    remove_stale_temporaries(target)
    tmp = target.parent / _temporary_name(target.name)
    try:
        fd = os.open(tmp, _CREATE, 0o666)
    except OSError as exc:
        raise _cannot_write(target, exc) from None
    with _discarded_on_failure(tmp, target), os.fdopen(fd, "wb") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())
    return tmp


def commit(tmp: Path, path: str | Path) -> Path:
    """Move a file from :func:`prepare` into place (atomic on one file system)."""
    target = Path(path)
    with _discarded_on_failure(tmp, target):
        os.replace(tmp, target)
    _sync_directory(target.parent)
    return target


def _sync_directory(directory: Path) -> None:
    """Flush a rename to disk (where directories can be opened)."""
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def discard(tmp: Path) -> None:
    """Remove an uncommitted temporary file (no error if it is gone)."""
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def write_together(files: Sequence[tuple[str | Path, Writer]]) -> list[Path]:
    """Write several files that must appear together: all are prepared, then moved into place.

    If preparing any of them fails (or is interrupted), none is written.  The
    moves themselves follow each other; one failing leaves the earlier ones
    in place and removes the rest.
    """
    pending: list[tuple[Path, Path]] = []
    try:
        for path, write in files:
            pending.append((prepare(path, write), Path(path)))
        done = []
        while pending:
            tmp, target = pending[0]
            done.append(commit(tmp, target))
            pending.pop(0)
        return done
    except BaseException:
        for tmp, _ in pending:
            discard(tmp)
        raise


def write_atomically(path: str | Path, data: bytes | Writer) -> Path:
    """Write ``data`` (bytes, or a function writing into a binary file) to ``path`` atomically."""
    if isinstance(data, bytes | bytearray):
        content = bytes(data)

        def write(fh: IO[bytes]) -> None:
            fh.write(content)

        return write_together([(path, write)])[0]
    return write_together([(path, data)])[0]
