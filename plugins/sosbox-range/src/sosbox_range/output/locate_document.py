"""The JSON of ``sosbox locate``: every epoch, the assumptions, the evaluation, the timing."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sosbox_range.localization.evaluation import EpochScore
from sosbox_range.localization.locate import EpochResult, LocateResult
from sosbox_range.output.document import software, units

__all__ = ["FORMAT", "FORMAT_VERSION", "locate_document"]

FORMAT = "sosbox-range-locate"
FORMAT_VERSION = 1


def _box(lo: Sequence[float] | None, hi: Sequence[float] | None) -> dict[str, Any] | None:
    return None if lo is None or hi is None else {"lo": list(lo), "hi": list(hi)}


def _epoch(result: EpochResult, score: EpochScore | None) -> dict[str, Any]:
    own = result.own
    out: dict[str, Any] = {
        "t": result.t,
        "box": _box(result.lo, result.hi),
        "area": result.area,
        "estimate": None if result.estimate is None else list(result.estimate),
        "status": result.status,
        "own_box": _box(own.lo, own.hi),
        "n_ranges": own.n_ranges,
        "tolerated": own.tolerated,
        "c_hi": own.c_hi,
        "cpu": own.cpu,
    }
    if score is not None:
        out["truth"] = None if score.truth is None else list(score.truth)
        out["contains_truth"] = score.contains_truth
        out["error"] = score.error
        out["truth_violations"] = score.truth_violations
        out["assumption_violated"] = score.assumption_violated
    return out


def locate_document(
    result: LocateResult,
    dim: int,
    inputs: dict[str, Any],
    scores: Sequence[EpochScore] | None = None,
    evaluation: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The result as the document ``-o FILE.json`` holds."""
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
        "epochs": [_epoch(r, s) for r, s in zip(result.epochs, per, strict=True)],
        "timing": {**result.timing, "tube_sweeps": result.sweeps},
    }
    if evaluation is not None:
        doc["evaluation"] = evaluation
    return doc
