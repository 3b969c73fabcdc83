"""The JSON of ``sosbox locate``: every epoch, the beacons, the assumptions, the evaluation.

Every other format of ``sosbox locate``
(:data:`~sosbox_range.output.locate_formats.LOCATE_FORMATS`) is made from this
document.  An epoch entry holds its own search's whole result (``own_box``,
``own_status``, the counts, ``witness``, ``cpu``), so that :func:`own_result`
rebuilds the :class:`~sosbox_range.localization.epoch_search.EpochBox` exactly
(JSON numbers round-trip): ``--resume`` reuses it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sosbox_range.localization.epoch_search import EpochBox
from sosbox_range.localization.epochs import Anchor
from sosbox_range.localization.evaluation import EpochScore
from sosbox_range.localization.locate import EpochResult, LocateResult
from sosbox_range.output.document import software, units

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "OWN_KEYS",
    "beacon_entries",
    "locate_document",
    "own_entry",
    "own_result",
]

FORMAT = "sosbox-range-locate"
FORMAT_VERSION = 1

#: The members of an epoch entry that hold its own search's result (:func:`own_entry`).
OWN_KEYS = (
    "t",
    "own_box",
    "own_status",
    "n_ranges",
    "tolerated",
    "c_hi",
    "clusters",
    "witness",
    "cpu",
)

#: Boxes of beacons (id -> lo, hi), those of a ``sosbox map`` result.
Boxes = Mapping[str, tuple[Sequence[float], Sequence[float]]]


def _box(lo: Sequence[float] | None, hi: Sequence[float] | None) -> dict[str, Any] | None:
    return None if lo is None or hi is None else {"lo": list(lo), "hi": list(hi)}


def _point(p: Sequence[float] | None) -> list[float] | None:
    return None if p is None else list(p)


def own_entry(own: EpochBox) -> dict[str, Any]:
    """The members :data:`OWN_KEYS` of an epoch's own search result, in that order."""
    return {
        "t": own.t,
        "own_box": _box(own.lo, own.hi),
        "own_status": own.status,
        "n_ranges": own.n_ranges,
        "tolerated": own.tolerated,
        "c_hi": own.c_hi,
        "clusters": own.clusters,
        "witness": _point(own.witness),
        "cpu": own.cpu,
    }


def _tuple(values: Sequence[float] | None) -> tuple[float, ...] | None:
    return None if values is None else tuple(float(v) for v in values)


def own_result(entry: Mapping[str, Any]) -> EpochBox:
    """The :class:`EpochBox` of an epoch entry (or of a streamed own line): the inverse of
    :func:`own_entry`.

    Raises
    ------
    KeyError, TypeError, ValueError
        A member is missing or of the wrong type (the caller names the line).
    """
    box = entry["own_box"]
    c_hi = entry["c_hi"]
    return EpochBox(
        float(entry["t"]),
        None if box is None else _tuple(box["lo"]),
        None if box is None else _tuple(box["hi"]),
        int(entry["n_ranges"]),
        int(entry["tolerated"]),
        None if c_hi is None else int(c_hi),
        int(entry["clusters"]),
        str(entry["own_status"]),
        _tuple(entry["witness"]),
        float(entry["cpu"]),
    )


def _epoch(result: EpochResult, score: EpochScore | None) -> dict[str, Any]:
    own = own_entry(result.own)
    out: dict[str, Any] = {
        "t": result.t,
        "box": _box(result.lo, result.hi),
        "area": result.area,
        "estimate": _point(result.estimate),
        "status": result.status,
        **{k: v for k, v in own.items() if k != "t"},
    }
    if score is not None:
        out["truth"] = _point(score.truth)
        out["contains_truth"] = score.contains_truth
        out["error"] = score.error
        out["truth_violations"] = score.truth_violations
        out["assumption_violated"] = score.assumption_violated
    return out


def beacon_entries(
    anchors: Mapping[str, Anchor], boxes: Boxes | None = None
) -> list[dict[str, Any]]:
    """The beacons the epochs range to: ``id``, ``position`` (the anchor's centre),
    ``radius`` (0: surveyed; a mapped beacon's half diagonal) and ``box`` (a mapped
    beacon's box, else null), in id order."""
    known = boxes or {}
    return [
        {
            "id": b,
            "position": list(a.centre),
            "radius": a.radius,
            "box": _box(*known[b]) if b in known else None,
        }
        for b, a in sorted(anchors.items())
    ]


def locate_document(
    result: LocateResult,
    dim: int,
    inputs: dict[str, Any],
    scores: Sequence[EpochScore] | None = None,
    evaluation: dict[str, Any] | None = None,
    beacons: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """The result as the document ``-o FILE.json`` holds (``beacons``: :func:`beacon_entries`)."""
    per = [None] * len(result.epochs) if scores is None else list(scores)
    doc: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "software": software(),
        "units": units(dim),
        "settings": {**result.assumptions, **inputs, "dim": dim},
        "guarantee": (
            "each epoch's box holds every position that violates at most `tolerated` of the "
            "epoch's window ranges, each within +-(error_bound + motion and beacon slack) of "
            "s times the range, s in scale_interval (1 without); the tube contraction keeps "
            "that as long as every epoch's assumptions hold"
        ),
        "beacons": [] if beacons is None else beacons,
        "epochs": [_epoch(r, s) for r, s in zip(result.epochs, per, strict=True)],
        "timing": {**result.timing, "tube_sweeps": result.sweeps},
    }
    if evaluation is not None:
        doc["evaluation"] = evaluation
    return doc
