"""``sosbox map --format csv``: one row per beacon, made from the JSON document.

Columns: ``id``, ``method``, ``status``, the box ``lo_x``, ``lo_y`` [``lo_z``],
``hi_x`` ... , ``size`` (m^2 or m^3), the box centre ``centre_x`` ..., the
``estimate_x`` ... (the point estimate inside the box when there is one, else
the centre; a baseline's point for both), the counts ``n_measurements``,
``outliers_tolerated``, ``outliers`` (certified in the box), ``leaves`` and
``clusters``; ``scale_lo``, ``scale_hi`` when a beacon has a certified scale
interval; ``elapsed`` (s);
with a truth file ``truth_x`` ..., ``error`` (m) and ``contains_truth``;
``message`` last.  Text cells (``id``, ``method``, ``status``,
``contains_truth``, ``message``) are quoted and numbers are not, so a reader
can tell an id ``007`` from the number 7 (``csv.QUOTE_NONNUMERIC``); a value
that does not exist (no box) is an empty quoted cell ``""``.  Numbers are
written with all their digits (Python's shortest round-trip form).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from typing import Any

import numpy as np

from sosbox_range.output.format_record import OutputFormat

__all__ = ["CSV", "cell", "columns", "csv_text", "row"]

_AXES = ("x", "y", "z")


def columns(dim: int, with_scale: bool, with_truth: bool) -> list[str]:
    """The header of a CSV result of ``dim`` coordinates."""
    axes = _AXES[:dim]
    head = ["id", "method", "status"]
    head += [f"lo_{a}" for a in axes] + [f"hi_{a}" for a in axes] + ["size"]
    head += [f"centre_{a}" for a in axes] + [f"estimate_{a}" for a in axes]
    head += ["n_measurements", "outliers_tolerated", "outliers", "leaves", "clusters"]
    if with_scale:
        head += ["scale_lo", "scale_hi"]
    head.append("elapsed")
    if with_truth:
        head += [f"truth_{a}" for a in axes] + ["error", "contains_truth"]
    return [*head, "message"]


def cell(value: Any) -> str | int | float:
    """A cell: numbers as they are (unquoted), everything else as text (quoted)."""
    if isinstance(value, np.generic):
        value = value.item()
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return value
    return str(value)


def _values(values: Sequence[Any] | None, dim: int) -> list[Any]:
    return [None] * dim if values is None else list(values)


def row(
    beacon: dict[str, Any], dim: int, with_scale: bool, with_truth: bool
) -> list[str | int | float]:
    """The cells of one ``beacons[]`` entry, in the order of :func:`columns`."""
    box = beacon.get("box")
    cells: list[Any] = [beacon["id"], beacon["method"], beacon["status"]]
    cells += _values(None if box is None else box["lo"], dim)
    cells += _values(None if box is None else box["hi"], dim)
    centre = beacon.get("centre") or beacon["estimate"]
    cells += [beacon["size"], *_values(centre, dim), *_values(beacon["estimate"], dim)]
    cells += [beacon["n_measurements"], beacon["outliers_tolerated"], beacon["outliers"]]
    cells += [beacon["leaves"], len(beacon["clusters"])]
    if with_scale:
        scale = beacon.get("scale")
        cells += [None, None] if scale is None else [scale["lo"], scale["hi"]]
    cells.append(beacon["elapsed"])
    if with_truth:
        cells += _values(beacon.get("truth"), dim)
        cells += [beacon.get("error"), beacon.get("contains_truth")]
    cells.append(beacon["message"])
    return [cell(v) for v in cells]


def csv_text(doc: dict[str, Any]) -> str:
    """The CSV form of a ``sosbox map`` JSON document (header row first)."""
    dim = int(doc["settings"]["dim"])
    beacons = doc["beacons"]
    with_scale = any("scale" in b for b in beacons)
    with_truth = any("truth" in b for b in beacons)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n", quoting=csv.QUOTE_NONNUMERIC)
    writer.writerow(columns(dim, with_scale, with_truth))
    for b in beacons:
        writer.writerow(row(b, dim, with_scale, with_truth))
    return out.getvalue()


def _render(doc: dict[str, Any], crs: str | None) -> bytes:
    return csv_text(doc).encode()


#: The record of the format.
CSV = OutputFormat("csv", (".csv",), _render)
