"""JSON Lines output of ``sosbox map``: one beacon object per line, streamed and resumable.

Each line is one entry of the JSON result's ``beacons`` list
(:func:`sosbox_range.output.beacon_to_dict`), compact, ending in a newline.
:class:`JsonlStream` appends a beacon's line and flushes it to disk as soon as
the beacon is mapped, so a run that is killed leaves every finished beacon;
:func:`read_stream` reads such a file back for ``--resume``, dropping a last
line cut short by the kill (the only line without its newline).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from sosbox.plugin_api import ConfigError, DataError, json_bytes, write_fully

__all__ = ["JsonlStream", "Resumed", "encode", "read_lines", "read_stream"]


def encode(beacon: dict[str, Any]) -> bytes:
    """One line: the beacon object as compact standard JSON and a newline."""
    return json_bytes(beacon, "-o", indent=None)


@dataclass
class Resumed:
    """The beacons an earlier run wrote to a JSON Lines file.

    Attributes
    ----------
    lines
        Beacon id -> its line as written (bytes, newline included), in file order.
    beacons
        Beacon id -> the parsed beacon object.
    kept
        Length in bytes of the complete lines (where appending resumes).
    truncated
        Whether a last line without its newline was dropped.
    """

    lines: dict[str, bytes] = field(default_factory=dict)
    beacons: dict[str, dict[str, Any]] = field(default_factory=dict)
    kept: int = 0
    truncated: bool = False


def read_stream(path: str | Path) -> Resumed:
    """The complete beacon lines of ``path`` (nothing if it does not exist).

    Raises
    ------
    DataError
        The file cannot be read, a complete line is not a JSON object with a
        string ``id``, or a beacon appears twice.
    """
    p = Path(path)
    if not p.exists():
        return Resumed()
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise DataError(f"{p}: cannot read ({exc.strerror or exc})") from None
    kept = data.rfind(b"\n") + 1
    out = Resumed(kept=kept, truncated=kept < len(data))
    for number, raw in enumerate(data[:kept].splitlines(keepends=True), start=1):
        if not raw.strip():
            continue
        beacon = _beacon(p, number, raw)
        if beacon["id"] in out.beacons:
            raise DataError(f"{p}, line {number}: beacon {beacon['id']!r} appears twice")
        out.lines[beacon["id"]] = raw
        out.beacons[beacon["id"]] = beacon
    return out


def _beacon(path: Path, number: int, raw: bytes) -> dict[str, Any]:
    what = "not a beacon line of `sosbox map --format jsonl`"
    try:
        beacon = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}, line {number}: {what} ({exc})") from None
    if not isinstance(beacon, dict) or not isinstance(beacon.get("id"), str):
        raise DataError(f"{path}, line {number}: {what} (no string id)")
    return beacon


def read_lines(path: str | Path) -> list[dict[str, Any]]:
    """The beacon objects of a JSON Lines result, in file order (a cut-off last line dropped)."""
    return list(read_stream(path).beacons.values())


class JsonlStream:
    """Appends beacon lines to a file (or a text stream) as beacons finish.

    The file is opened at the first line, so a run refused before any beacon
    is mapped leaves an existing file alone.  Writing starts ``keep`` bytes
    into it (the complete lines of a resumed file; 0 replaces it).  Each line
    is flushed and synced before :meth:`write` returns.
    """

    def __init__(self, target: str | Path | IO[bytes], keep: int = 0) -> None:
        self._target = target
        self._keep = keep
        self._fh: IO[bytes] | None = None
        self.lines: dict[str, bytes] = {}

    def write(self, beacon: dict[str, Any]) -> None:
        """Append the line of ``beacon`` and push it to disk."""
        line = encode(beacon)
        try:
            fh = self._open()
            write_fully(fh, line)
            if isinstance(self._target, str | Path):
                os.fsync(fh.fileno())
        except BrokenPipeError:
            raise  # standard output's reader has gone: the command line says so
        except OSError as exc:
            raise ConfigError(f"{self._target}: cannot write ({exc.strerror or exc})") from None
        self.lines[beacon["id"]] = line

    def _open(self) -> IO[bytes]:
        if self._fh is None:
            if not isinstance(self._target, str | Path):
                self._fh = self._target
            else:
                path = Path(self._target)
                path.parent.mkdir(parents=True, exist_ok=True)
                keep = self._keep if path.is_file() else 0
                fh = path.open("r+b" if keep else "wb")
                fh.truncate(keep)
                fh.seek(keep)
                self._fh = fh
        return self._fh

    def close(self) -> None:
        """Close the file (a text stream given is left open)."""
        if self._fh is not None and isinstance(self._target, str | Path):
            self._fh.close()
        self._fh = None
