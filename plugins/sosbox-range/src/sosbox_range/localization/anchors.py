"""The beacons ``sosbox locate`` ranges to: surveyed points, or boxes of a ``sosbox map`` result.

A surveyed beacon is an :class:`~sosbox_range.localization.epochs.Anchor` of
radius 0.  A mapped beacon is known only to lie in its box (``ok``: the best
cluster's box; ``ambiguous``: the hull of every surviving cluster, ``hull``):
with ``c`` the box centre and ``h`` its half diagonal, ``|x - p| `` is within
``h`` of ``|x - c|`` for every ``p`` of the box, so the anchor is ``c`` with
radius ``h`` (rounded up).  Beacons without a box are left out and named.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sosbox.plugin_api import DataError
from sosbox_range.io.measurements import load_truth
from sosbox_range.localization.epochs import Anchor

__all__ = ["anchors_from_file", "anchors_from_points", "mapped_boxes"]


def anchors_from_points(points: Mapping[str, tuple[float, ...]]) -> dict[str, Anchor]:
    """Surveyed beacons: radius 0."""
    return {b: Anchor(tuple(float(v) for v in p)) for b, p in points.items()}


def _used_boxes(doc: dict[str, object], path: Path) -> tuple[dict[str, Any], list[str]]:
    """The box of every beacon with one (``ok``: its box; ``ambiguous``: the hull), and the
    ids of the others."""
    beacons = doc.get("beacons")
    if not isinstance(beacons, list):
        raise DataError(f"{path}: a sosbox map result without a beacons list")
    out: dict[str, Any] = {}
    left_out = []
    for b in beacons:
        box = (b.get("hull") or b.get("box")) if isinstance(b, dict) else None
        if not isinstance(b, dict) or b.get("status") not in ("ok", "ambiguous") or not box:
            left_out.append(str(b.get("id")) if isinstance(b, dict) else "?")
            continue
        out[str(b["id"])] = box
    return out, left_out


def _from_map(doc: dict[str, object], path: Path) -> tuple[dict[str, Anchor], list[str]]:
    boxes, left_out = _used_boxes(doc, path)
    out: dict[str, Anchor] = {}
    for beacon_id, box in boxes.items():
        lo, hi = np.asarray(box["lo"], dtype=np.float64), np.asarray(box["hi"], dtype=np.float64)
        centre = (lo + hi) / 2
        half = float(np.nextafter(np.linalg.norm(hi - lo) / 2 * (1 + 1e-12), np.inf))
        out[beacon_id] = Anchor(tuple(float(v) for v in centre), half)
    return out, left_out


def _map_result(p: Path) -> dict[str, object]:
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DataError(f"{p}: cannot read a sosbox map result ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != "sosbox-range-map":
        raise DataError(f"{p}: not a sosbox map result (format sosbox-range-map)")
    return doc


def anchors_from_file(path: str | Path) -> tuple[dict[str, Anchor], list[str]]:
    """The anchors of ``--beacons``: a ``beacon_id,x,y[,z]`` CSV or a ``sosbox map`` JSON.

    Returns the anchors and the ids of mapped beacons left out (no box).
    """
    p = Path(path)
    if p.suffix.lower() == ".json":
        return _from_map(_map_result(p), p)
    return anchors_from_points(load_truth(p)), []


def mapped_boxes(path: str | Path) -> dict[str, tuple[list[float], list[float]]]:
    """The box (``lo``, ``hi``) of each beacon :func:`anchors_from_file` takes from a
    ``sosbox map`` JSON (none for a CSV of surveyed beacons): drawn, and written."""
    p = Path(path)
    if p.suffix.lower() != ".json":
        return {}
    boxes = _used_boxes(_map_result(p), p)[0]
    return {b: ([float(v) for v in x["lo"]], [float(v) for v in x["hi"]]) for b, x in boxes.items()}
