"""The JSON result of ``sosbox map``, its summary table, and atomic writes.

The JSON format is described in docs/range-mapping.md and by the JSON Schema
docs/schema/sosbox-range-map.schema.json; the other formats (CSV, GeoJSON,
JSON Lines) are made from it (:mod:`sosbox_range.output.formats`).  Files are written
with sosbox's atomic writer (:mod:`sosbox.plugin_api`): ``prepare`` each file
of a group, then ``commit`` them (or :func:`write_together`).  A baseline's
result (:class:`~sosbox_range.estimators.registry.EstimateResult`) has no search: its
entry holds the same keys, with no clusters, leaves or statistics.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sosbox.plugin_api import LEAF_KINDS, commit, discard, dumps, prepare, write_together
from sosbox.plugin_api import write_atomically as atomic_write
from sosbox_range.estimators.registry import EstimateResult
from sosbox_range.mapping.results import BeaconOutcome, BeaconResult, MappingResult
from sosbox_range.output.chosen_report import chosen_footer, chosen_summary

__all__ = [
    "atomic_write",
    "beacon_to_dict",
    "commit",
    "discard",
    "format_table",
    "leaf_boxes",
    "prepare",
    "software",
    "to_dict",
    "to_json",
    "units",
    "write_together",
]

FORMAT_VERSION = 1


def beacon_to_dict(b: BeaconOutcome, leaves: bool = False) -> dict[str, Any]:
    """One entry of the ``beacons`` list (and one line of JSON Lines output).

    With ``leaves`` it holds ``leaf_boxes``, every leaf of the search
    (:func:`leaf_boxes`); a result without its search (a worker's summary, an
    estimate) has none.
    """
    out: dict[str, Any] = {
        "id": b.id,
        "method": b.method,
        "box": _corners(b.box),
        "size": b.size,
        "estimate": None if b.estimate is None else list(b.estimate),
        "n_measurements": b.n_measurements,
        "outliers_tolerated": b.outliers_tolerated,
    }
    out.update(_search_entries(b) if isinstance(b, BeaconResult) else _estimate_entries(b))
    if isinstance(b, EstimateResult) and b.details:
        out["details"] = b.details
    if isinstance(b, BeaconResult):
        out.update(_unknown_entries(b))
    if b.truth is not None:
        out["truth"] = list(b.truth)
        out["contains_truth"] = b.contains_truth
        out["error"] = b.error
        out["truth_cluster"] = b.truth_cluster if isinstance(b, BeaconResult) else None
    if leaves:
        out["leaf_boxes"] = leaf_boxes(b)
    return out


def leaf_boxes(b: BeaconOutcome) -> list[dict[str, Any]]:
    """The leaves of a beacon's search: ``lo``, ``hi``, ``outliers`` and ``kind`` each.

    Leaves span every searched axis (the position, then extra unknowns such
    as the scale ``s``); ``outliers`` is the leaf's certified count of
    inconsistent ranges.  Empty without a kept search.
    """
    search = b.search if isinstance(b, BeaconResult) else None
    if search is None:
        return []
    return [
        {"lo": lo.tolist(), "hi": hi.tolist(), "outliers": int(k), "kind": LEAF_KINDS[int(kind)]}
        for lo, hi, k, kind in zip(
            search.leaves_lo, search.leaves_hi, search.leaf_outliers, search.leaf_kinds, strict=True
        )
    ]


def _unknown_entries(b: BeaconResult) -> dict[str, Any]:
    """The best cluster's ``extras``, the certified ``scale``, ``budget`` and ``tightening``."""
    out: dict[str, Any] = {}
    if b.extras:
        out["extras"] = {k: list(v) for k, v in b.extras.items()}
    if b.family.endswith("-scale"):
        out["scale"] = None if b.scale is None else {"lo": b.scale[0], "hi": b.scale[1]}
    if b.budget is not None:
        out["budget"] = dict(b.budget)
    if b.tightening is not None:
        out["tightening"] = dict(b.tightening)
    if b.status == "ambiguous" and len(b.clusters) > 1:
        out["hull"] = _corners(b.hull)
    if b.point is not None:
        out["centre"] = None if b.centre is None else list(b.centre)
        out["point_estimate"] = dict(b.point)
    if b.chosen:
        out["chosen"] = dict(b.chosen)
    return out


def _corners(corners: Sequence[Sequence[float]] | None) -> dict[str, list[float]] | None:
    return None if corners is None else {"lo": list(corners[0]), "hi": list(corners[1])}


def _search_entries(b: BeaconResult) -> dict[str, Any]:
    kinds = list(b.cluster_kinds) + [None] * (len(b.clusters) - len(b.cluster_kinds))
    return {
        "outliers": b.outliers,
        "leaves": b.leaves,
        "clusters": [
            {
                "lo": list(c.lo),
                "hi": list(c.hi),
                "support": c.support,
                "size": c.size,
                "outliers": c.outliers,
                "kind": kind,
            }
            for c, kind in zip(b.clusters, kinds, strict=True)
        ],
        "status": b.status,
        "message": b.message,
        "stop_reason": b.stop_reason,
        "family": b.family,
        "initial_box": _corners(b.initial_box),
        "leaf_kinds": dict(b.leaf_kinds),
        "stats": dict(b.stats),
        "elapsed": b.elapsed,
    }


def _estimate_entries(b: EstimateResult) -> dict[str, Any]:
    """The search's keys, empty: an estimate has no paving."""
    return {
        "outliers": None,
        "leaves": 0,
        "clusters": [],
        "status": b.status,
        "message": b.message,
        "stop_reason": "none",
        "family": b.method,
        "initial_box": None,
        "leaf_kinds": {},
        "stats": {},
        "elapsed": b.elapsed,
    }


def software() -> dict[str, str]:
    """The versions of the software that made a result."""
    import sosbox
    import sosbox_range

    return {"sosbox": sosbox.__version__, "sosbox-range": sosbox_range.__version__}


def units(dim: int) -> dict[str, str]:
    """The units of a result: coordinates and errors in metres, sizes in m^2 (2D) or m^3 (3D)."""
    return {"length": "m", "size": "m^2" if dim == 2 else "m^3", "time": "s"}


def to_dict(
    result: MappingResult, inputs: dict[str, Any] | None = None, leaves: bool = False
) -> dict[str, Any]:
    """The whole JSON result: ``beacons``, ``settings`` (enough to rerun) and ``timing``.

    ``inputs`` (file paths the command read) are added under ``settings``;
    ``software`` and ``units`` say what made the result and in which units;
    ``leaves`` adds each beacon's ``leaf_boxes``.
    """
    settings = result.options.to_dict()
    settings["dim"] = result.dim
    settings["measurements"] = result.source
    settings.update(inputs or {})
    chosen = chosen_summary(result)
    if chosen is not None:
        settings["chosen"] = chosen
    return {
        "format": "sosbox-range-map",
        "format_version": FORMAT_VERSION,
        "software": software(),
        "units": units(result.dim),
        "beacons": [beacon_to_dict(b, leaves) for b in result.beacons],
        "settings": settings,
        "timing": {
            "total": result.total,
            "per_beacon": {b.id: b.elapsed for b in result.beacons},
            "wall": result.wall,
            "jobs": result.jobs,
        },
    }


def to_json(
    result: MappingResult, inputs: dict[str, Any] | None = None, leaves: bool = False
) -> str:
    """:func:`to_dict` as indented JSON (non-finite numbers are refused)."""
    return dumps(to_dict(result, inputs, leaves)) + "\n"


def _fmt(values: Sequence[float] | None, digits: int = 2) -> str:
    if values is None:
        return "-"
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + ")"


def format_table(result: MappingResult) -> str:
    """A short plain-text table: beacon, box, size, estimate (and truth checks)."""
    with_truth = any(b.truth is not None for b in result.beacons)
    unit = "m^2" if result.dim == 2 else "m^3"
    head = ["beacon", "box lo", "box hi", f"size [{unit}]", "estimate", "status"]
    with_scale = any(u.name == "s" for u in result.options.model.extra_unknowns)
    if with_scale:
        head.insert(4, "s interval")
    if with_truth:
        head += ["error [m]", "contains truth"]
    rows = [head]
    for b in result.beacons:
        row = [
            b.id,
            _fmt(None if b.box is None else b.box[0]),
            _fmt(None if b.box is None else b.box[1]),
            "-" if b.size is None else f"{b.size:.4g}",
            _fmt(b.estimate),
            b.status,
        ]
        if with_scale:
            scale = b.scale if isinstance(b, BeaconResult) else None
            row.insert(4, "-" if scale is None else f"[{scale[0]:.3f}, {scale[1]:.3f}]")
        if with_truth:
            row += [
                "-" if b.error is None else f"{b.error:.3f}",
                "-" if b.contains_truth is None else ("yes" if b.contains_truth else "NO"),
            ]
        rows.append(row)
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = [
        "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip() for r in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append(
        f"{len(result.beacons)} beacons, searched in {result.total:.2f} s "
        f"(wall {result.wall:.2f} s, {result.jobs} job{'s' if result.jobs > 1 else ''})"
    )
    lines += chosen_footer(result)
    return "\n".join(lines)
