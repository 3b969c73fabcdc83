"""``sosbox locate --format jsonl``: a header line, then a line per epoch; streamed, resumable.

Every line is a compact JSON object with a ``record`` member saying what it is:

* ``header`` (the first line): ``format``, ``format_version``, ``software``,
  ``units``, ``settings`` (while the run goes on only ``error_bound`` and, when
  chosen from the data, ``chosen``; at the end the JSON's), and at the end
  ``guarantee`` and ``beacons`` too; written by ``sosbox locate``, also a
  ``fingerprint`` (:mod:`~sosbox_range.output.locate_fingerprint`);
* ``own``: one epoch's own search, appended (and synced) as soon as it ends:
  the members :data:`~sosbox_range.output.locate_document.OWN_KEYS`;
* ``epoch``: one entry of the JSON's ``epochs`` (its own search's members
  included);
* ``summary`` (the last line): ``timing`` and, with ``--truth``, ``evaluation``.

The tube contraction and the estimates need every epoch's own box, so the
``epoch`` lines can only be written at the end: while ``sosbox locate`` runs,
the file holds the header and the ``own`` lines; when it ends, the file is
replaced (atomically) by the header, the ``epoch`` lines in time order and the
summary.  ``--resume`` reads either kind of file back (:func:`read_locate_stream`):
the own results of its ``own`` and ``epoch`` lines are reused, the other epochs
are searched, then the tube and the estimates run over all of them, so a
resumed run writes what an uninterrupted one would (CPU times aside).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sosbox.plugin_api import ConfigError, DataError, json_bytes
from sosbox_range.localization.epoch_search import EpochBox
from sosbox_range.output.format_record import OutputFormat
from sosbox_range.output.locate_document import FORMAT, FORMAT_VERSION, own_entry, own_result

__all__ = [
    "LOCATE_JSONL",
    "LocateResumed",
    "header_line",
    "jsonl_lines",
    "own_line",
    "read_locate_stream",
]

#: The members of the header copied from the JSON document, in this order.
_HEADER = ("format", "format_version", "software", "units", "settings", "guarantee", "beacons")


def _encode(obj: dict[str, Any]) -> bytes:
    return json_bytes(obj, "-o", indent=None)


def header_line(doc: dict[str, Any], fingerprint: dict[str, Any] | None = None) -> dict[str, Any]:
    """The header of ``doc`` (the members of :data:`_HEADER` it has), with ``fingerprint``."""
    line: dict[str, Any] = {"record": "header", **{k: doc[k] for k in _HEADER if k in doc}}
    if fingerprint is not None:
        line["fingerprint"] = fingerprint
    return line


def own_line(own: EpochBox) -> dict[str, Any]:
    """The line streamed when an epoch's own search ends."""
    return {"record": "own", **own_entry(own)}


def jsonl_lines(doc: dict[str, Any], fingerprint: dict[str, Any] | None = None) -> bytes:
    """The final file of the JSON document ``doc``: header, epoch lines, summary."""
    lines = [header_line(doc, fingerprint)]
    lines += [{"record": "epoch", **e} for e in doc["epochs"]]
    summary: dict[str, Any] = {"record": "summary", "timing": doc["timing"]}
    if "evaluation" in doc:
        summary["evaluation"] = doc["evaluation"]
    lines.append(summary)
    return b"".join(_encode(line) for line in lines)


def _render(doc: dict[str, Any], crs: str | None) -> bytes:
    return jsonl_lines(doc)


#: The record of the format.
LOCATE_JSONL = OutputFormat("jsonl", (".jsonl", ".ndjson"), _render, streams=True)


@dataclass
class LocateResumed:
    """What an earlier run wrote to a JSON Lines file.

    Attributes
    ----------
    header
        Its header line (None: no file, or no complete line).
    own
        Epoch time -> its own search's result, from the ``own`` and ``epoch`` lines.
    kept
        Length in bytes of the complete lines (where appending resumes).
    truncated
        Whether a last line cut short (no newline) was dropped.
    """

    header: dict[str, Any] | None = None
    own: dict[float, EpochBox] = field(default_factory=dict)
    kept: int = 0
    truncated: bool = False


def _parsed(path: Path, number: int, raw: bytes) -> dict[str, Any]:
    try:
        line = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}, line {number}: not a JSON object ({exc})") from None
    if not isinstance(line, dict):
        raise DataError(f"{path}, line {number}: not a JSON object")
    return line


def _not_ours(path: Path) -> ConfigError:
    return ConfigError(
        f"--resume: {path} is not a `sosbox locate --format jsonl` file (its first line is "
        "no locate header); write to another file, or remove it to start over"
    )


def read_locate_stream(path: str | Path) -> LocateResumed:
    """The header and the epochs' own results in ``path`` (nothing if it does not exist).

    A last line without its newline (a run killed while writing it) is dropped.

    Raises
    ------
    ConfigError
        The first line is not a locate header (another command's file).
    DataError
        The file cannot be read, a complete line is not a JSON object, not a
        known record, an own result with a member missing, or an epoch twice.
    """
    p = Path(path)
    if not p.exists():
        return LocateResumed()
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise DataError(f"{p}: cannot read ({exc.strerror or exc})") from None
    kept = data.rfind(b"\n") + 1
    out = LocateResumed(kept=kept, truncated=kept < len(data))
    numbered = [(n, raw) for n, raw in enumerate(data[:kept].splitlines(), 1) if raw.strip()]
    if not numbered:
        return out
    number, raw = numbered[0]
    try:
        header = _parsed(p, number, raw)
    except DataError:
        raise _not_ours(p) from None
    if header.get("record") != "header" or header.get("format") != FORMAT:
        raise _not_ours(p)
    if header.get("format_version") != FORMAT_VERSION:
        raise ConfigError(
            f"--resume: {p} is of format version {header.get('format_version')}, this "
            f"sosbox-range writes {FORMAT_VERSION}; write to another file"
        )
    out.header = header
    for number, raw in numbered[1:]:
        line = _parsed(p, number, raw)
        record = line.get("record")
        if record == "summary":
            continue
        if record not in ("own", "epoch"):
            raise DataError(f"{p}, line {number}: unknown record {record!r}")
        try:
            own = own_result(line)
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"{p}, line {number}: not a complete epoch result ({exc!r})") from None
        if own.t in out.own:
            raise DataError(f"{p}, line {number}: the epoch at t = {own.t!r} appears twice")
        out.own[own.t] = own
    return out
