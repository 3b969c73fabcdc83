"""JSON Lines output of ``sosbox map``: one beacon object per line, streamed and resumable.

Each line is one entry of the JSON result's ``beacons`` list
(:func:`sosbox_range.output.document.beacon_to_dict`) plus, when ``sosbox map`` writes
it, a ``fingerprint`` member (:mod:`sosbox_range.output.fingerprint`), compact,
ending in a newline.  :class:`JsonlStream` appends a beacon's line and syncs
it to disk as soon as the beacon is mapped, so a run that is killed leaves
every finished beacon; a write that fails (a full disk) takes its partial line
back.  :func:`read_stream` reads such a file back for ``--resume``, dropping a
last line cut short by a kill (the only line without its newline) and the
lines that are not complete, fingerprinted beacon results.
"""

from __future__ import annotations

import contextlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from sosbox.plugin_api import ConfigError, DataError, json_bytes, write_fully
from sosbox_range.output.fingerprint import member_problem

__all__ = [
    "REQUIRED",
    "Dropped",
    "JsonlStream",
    "Resumed",
    "abandon",
    "encode",
    "read_lines",
    "read_stream",
]

#: The members of every beacon object (those ``#/$defs/beacon`` of the schema requires).
REQUIRED = (
    "id",
    "method",
    "box",
    "size",
    "estimate",
    "n_measurements",
    "outliers_tolerated",
    "outliers",
    "leaves",
    "clusters",
    "status",
    "message",
    "stop_reason",
    "family",
    "initial_box",
    "leaf_kinds",
    "stats",
    "elapsed",
)


def encode(beacon: dict[str, Any]) -> bytes:
    """One line: the beacon object as compact standard JSON and a newline."""
    return json_bytes(beacon, "-o", indent=None)


@dataclass(frozen=True)
class Dropped:
    """A complete line ``--resume`` does not keep: its number, beacon id and why."""

    line: int
    id: str
    reason: str


@dataclass
class Resumed:
    """The beacons an earlier run wrote to a JSON Lines file.

    Attributes
    ----------
    lines
        Beacon id -> its line as written (bytes, newline included), in file order.
    beacons
        Beacon id -> the parsed beacon object (with its ``fingerprint``).
    kept
        Length in bytes of the complete lines (where appending resumes).
    truncated
        Whether a last line without its newline was dropped.
    dropped
        The lines that are not complete beacon results (mapped again).
    """

    lines: dict[str, bytes] = field(default_factory=dict)
    beacons: dict[str, dict[str, Any]] = field(default_factory=dict)
    kept: int = 0
    truncated: bool = False
    dropped: list[Dropped] = field(default_factory=list)


def _parse(p: Path) -> tuple[int, int, list[tuple[int, bytes, dict[str, Any]]]]:
    """``(length of the complete lines, file length, [(number, line, object)])``."""
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise DataError(f"{p}: cannot read ({exc.strerror or exc})") from None
    kept = data.rfind(b"\n") + 1
    lines = data[:kept].splitlines(keepends=True)
    return (
        kept,
        len(data),
        [(n, raw, _beacon(p, n, raw)) for n, raw in enumerate(lines, 1) if raw.strip()],
    )


def _beacon(path: Path, number: int, raw: bytes) -> dict[str, Any]:
    what = "not a beacon line of `sosbox map --format jsonl`"
    try:
        beacon = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}, line {number}: {what} ({exc})") from None
    if not isinstance(beacon, dict) or not isinstance(beacon.get("id"), str):
        raise DataError(f"{path}, line {number}: {what} (no string id)")
    return beacon


def _incomplete(beacon: dict[str, Any]) -> str | None:
    """Why ``beacon`` is not a complete result to keep (None if it is one)."""
    missing = [k for k in REQUIRED if k not in beacon]
    if missing:
        return f"not a complete result: no {missing[0]!r}"
    if beacon["status"] == "failed":
        return "status failed: its search did not finish"
    return member_problem(beacon.get("fingerprint"))


def read_stream(path: str | Path) -> Resumed:
    """The complete, fingerprinted beacon lines of ``path`` (nothing if it does not exist).

    A line that is a beacon object but not a complete result (a member
    missing, ``status: "failed"``, no or a broken fingerprint) is not kept:
    it is listed in ``dropped``.

    Raises
    ------
    DataError
        The file cannot be read, a complete line is not a JSON object with a
        string ``id``, or a beacon appears twice.
    ConfigError
        No line has a fingerprint (an older version's file): nothing shows
        that it matches the run.
    """
    p = Path(path)
    if not p.exists():
        return Resumed()
    kept, size, parsed = _parse(p)
    out = Resumed(kept=kept, truncated=kept < size)
    for number, raw, beacon in parsed:
        reason = _incomplete(beacon)
        if reason is not None:
            out.dropped.append(Dropped(number, beacon["id"], reason))
            continue
        if beacon["id"] in out.beacons:
            raise DataError(f"{p}, line {number}: beacon {beacon['id']!r} appears twice")
        out.lines[beacon["id"]] = raw
        out.beacons[beacon["id"]] = beacon
    if parsed and not any("fingerprint" in b for _, _, b in parsed):
        raise ConfigError(
            f"--resume: {p} has no fingerprint (written by an older sosbox-range, or not by "
            "`sosbox map --format jsonl`), so nothing shows it was written with this run's "
            "settings and data; write to another file, or remove it to start over"
        )
    return out


def read_lines(path: str | Path) -> list[dict[str, Any]]:
    """The beacon objects of a JSON Lines result, in file order (a cut-off last line dropped).

    Raises
    ------
    DataError
        A complete line is not a JSON object with a string ``id``, or a
        beacon appears twice.
    """
    p = Path(path)
    seen: dict[str, dict[str, Any]] = {}
    for number, _, beacon in _parse(p)[2]:
        if beacon["id"] in seen:
            raise DataError(f"{p}, line {number}: beacon {beacon['id']!r} appears twice")
        seen[beacon["id"]] = beacon
    return list(seen.values())


def abandon(stream: IO[Any]) -> None:
    """Point the descriptor of ``stream`` at the null device: its unwritten bytes go nowhere.

    Otherwise the interpreter's last flush of standard output fails again
    and prints a traceback of its own.
    """
    with contextlib.suppress(OSError, ValueError, AttributeError):
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, stream.fileno())
        finally:
            os.close(null)


class JsonlStream:
    """Appends beacon lines to a file (or a binary stream) as beacons finish.

    The file is opened at the first line, so a run refused before any beacon
    is mapped leaves an existing file alone.  Writing starts ``keep`` bytes
    into it (the complete lines of a resumed file; 0 replaces it).  Each line
    is written unbuffered and synced before :meth:`write` returns; a line
    that cannot be written whole is truncated away, so the file keeps only
    complete lines (and a file this stream created with none is removed).
    The lines written are kept in :attr:`lines` by their member ``key`` (the
    beacon ``id``; None keeps none: ``sosbox locate`` rewrites its file from
    the result).
    """

    def __init__(
        self, target: str | Path | IO[bytes], keep: int = 0, key: str | None = "id"
    ) -> None:
        self._target = target
        self._keep = keep
        self._key = key
        self._fd: int | None = None
        self._end = 0
        self._created = False
        self._failed = False
        self.lines: dict[str, bytes] = {}

    @property
    def _path(self) -> Path | None:
        return Path(self._target) if isinstance(self._target, str | Path) else None

    def write(self, beacon: dict[str, Any]) -> None:
        """Append the line of ``beacon`` and push it to disk.

        Raises
        ------
        ConfigError
            The line cannot be written (the file keeps the lines before it).
        """
        line = encode(beacon)
        target = self._target
        try:
            if isinstance(target, str | Path):
                self._append(Path(target), line)
            else:
                write_fully(target, line)
        except OSError as exc:
            self._failed = True
            raise ConfigError(self._cannot_write(exc)) from None
        if self._key is not None:
            self.lines[str(beacon[self._key])] = line

    def _cannot_write(self, exc: OSError) -> str:
        reason = exc.strerror or str(exc)
        if not isinstance(self._target, str | Path):
            abandon(self._target)
            return f"-o -: cannot write to standard output ({reason})"
        kept = ""
        if self._end:
            kept = "; its complete lines are kept: make room and run again with --resume"
        return f"{self._path}: cannot write ({reason}){kept}"

    def _append(self, path: Path, line: bytes) -> None:
        if self._fd is None:
            path.parent.mkdir(parents=True, exist_ok=True)
            keep = self._keep if path.is_file() else 0
            self._created = not path.exists()
            self._fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o666)
            os.ftruncate(self._fd, keep)
            self._end = keep
        fd, start = self._fd, self._end
        try:
            os.lseek(fd, start, os.SEEK_SET)
            view = memoryview(line)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        except OSError:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, start)
            raise
        self._end = start + len(line)

    def close(self) -> None:
        """Close the file (a stream given is left open); never fails after a failed write.

        Raises
        ------
        ConfigError
            Closing reports an error of its own (after only good writes).
        """
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            os.close(fd)
        except OSError as exc:
            if not self._failed:
                self._failed = True
                raise ConfigError(self._cannot_write(exc)) from None
        finally:
            path = self._path
            if self._failed and self._created and self._end == 0 and path is not None:
                with contextlib.suppress(OSError):
                    path.unlink()
