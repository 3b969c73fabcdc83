"""``sosbox locate --format csv``: one row per epoch, made from the JSON document.

Columns: ``t`` (s), ``status``, the box after the tube ``lo_x``, ``lo_y``,
``hi_x``, ``hi_y``, its ``area`` (m^2), the ``estimate_x``, ``estimate_y``
inside it, ``n_ranges`` (in the epoch's window) and ``tolerated`` (its
outlier budget); with ``--truth`` also ``truth_x``, ``truth_y``,
``contains_truth``, ``error`` (of the estimate, m) and ``assumption_violated``.
The conventions are those of ``sosbox map``'s CSV
(:mod:`~sosbox_range.output.csv_format`): a header row and no comment lines,
text cells (``status``, ``true``/``false``) quoted and numbers not
(``csv.QUOTE_NONNUMERIC``), a value that does not exist (no box, no truth at
that time) an empty quoted cell ``""``, numbers with all their digits.  The
own search's box, ``c_hi`` and the witness are in the JSON only.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from typing import Any

from sosbox_range.output.csv_format import cell
from sosbox_range.output.format_record import OutputFormat

__all__ = ["LOCATE_CSV", "columns", "csv_text", "row"]

_AXES = ("x", "y", "z")


def columns(dim: int, with_truth: bool) -> list[str]:
    """The header of a CSV result of ``dim`` coordinates."""
    axes = _AXES[:dim]
    head = ["t", "status", *(f"lo_{a}" for a in axes), *(f"hi_{a}" for a in axes), "area"]
    head += [f"estimate_{a}" for a in axes] + ["n_ranges", "tolerated"]
    if with_truth:
        head += [f"truth_{a}" for a in axes]
        head += ["contains_truth", "error", "assumption_violated"]
    return head


def _values(values: Sequence[Any] | None, dim: int) -> list[Any]:
    return [None] * dim if values is None else list(values)


def row(epoch: dict[str, Any], dim: int, with_truth: bool) -> list[str | int | float]:
    """The cells of one ``epochs[]`` entry, in the order of :func:`columns`."""
    box = epoch["box"]
    cells: list[Any] = [epoch["t"], epoch["status"]]
    cells += _values(None if box is None else box["lo"], dim)
    cells += _values(None if box is None else box["hi"], dim)
    cells += [epoch["area"], *_values(epoch["estimate"], dim)]
    cells += [epoch["n_ranges"], epoch["tolerated"]]
    if with_truth:
        cells += _values(epoch.get("truth"), dim)
        cells += [epoch.get("contains_truth"), epoch.get("error")]
        cells.append(epoch.get("assumption_violated"))
    return [cell(v) for v in cells]


def csv_text(doc: dict[str, Any]) -> str:
    """The CSV form of a ``sosbox locate`` JSON document (header row first)."""
    dim = int(doc["settings"]["dim"])
    epochs = doc["epochs"]
    with_truth = "evaluation" in doc or any("truth" in e for e in epochs)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n", quoting=csv.QUOTE_NONNUMERIC)
    writer.writerow(columns(dim, with_truth))
    for e in epochs:
        writer.writerow(row(e, dim, with_truth))
    return out.getvalue()


def _render(doc: dict[str, Any], crs: str | None) -> bytes:
    return csv_text(doc).encode()


#: The record of the format.
LOCATE_CSV = OutputFormat("csv", (".csv",), _render)
