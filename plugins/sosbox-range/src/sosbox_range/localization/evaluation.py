"""A localization run scored against a true path: containment, trajectory error, box areas.

Only epochs inside the true path's time span are scored.  ``ate`` is the
root mean square of the estimates' distances to the true positions (the
absolute trajectory error, no alignment: the frame is the beacons').  An
epoch's ``assumption_violated`` says whether the true position itself
violates more of its window's ranges than the epoch's budget, with the band
and slack used: the guarantee does not cover such an epoch, so a miss there
is the assumptions', not the certificate's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox_range.localization.epochs import Epoch
from sosbox_range.localization.locate import EpochResult
from sosbox_range.mapping.point_count import counts_at
from sosbox_range.models.range_models import BoundedError

__all__ = ["EpochScore", "evaluate"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EpochScore:
    """One epoch against the truth (``truth`` None: outside the true path's span)."""

    truth: tuple[float, ...] | None
    contains_truth: bool | None
    error: float | None
    truth_violations: int | None
    assumption_violated: bool | None


def _score(epoch: Epoch, result: EpochResult, truth: FloatArray, model: BoundedError) -> EpochScore:
    if np.isnan(truth).any():
        return EpochScore(None, None, None, None, None)
    point = tuple(float(v) for v in truth)
    error = None
    if result.estimate is not None:
        error = float(np.linalg.norm(np.subtract(result.estimate, truth)))
    violations = None
    violated = None
    if len(epoch):
        bands = model.error_bound + epoch.slack
        counted = counts_at(truth[None, :], epoch.centres, epoch.ranges, model, bands=bands)
        violations = int(counted.counts[0])
        violated = violations > result.own.tolerated
    return EpochScore(point, result.contains(truth), error, violations, violated)


def evaluate(
    epochs: Sequence[Epoch],
    results: Sequence[EpochResult],
    truth: FloatArray,
    model: BoundedError,
) -> tuple[list[EpochScore], dict[str, Any]]:
    """Per epoch scores and the summary, ``truth`` the ``(n, dim)`` true positions (NaN: none)."""
    scores = [_score(e, r, t, model) for e, r, t in zip(epochs, results, truth, strict=True)]
    scored = [(s, r) for s, r in zip(scores, results, strict=True) if s.truth is not None]
    contained = sum(1 for s, _ in scored if s.contains_truth)
    errors = np.array([s.error for s, _ in scored if s.error is not None], dtype=np.float64)
    areas = np.array([r.area for _, r in scored if r.area is not None], dtype=np.float64)
    missed = [(s, r) for s, r in scored if not s.contains_truth]
    summary = {
        "epochs": len(scored),
        "contained": contained,
        "contained_fraction": contained / len(scored) if scored else None,
        "ate": float(np.sqrt(np.mean(errors**2))) if errors.size else None,
        "median_error": float(np.median(errors)) if errors.size else None,
        "median_area": float(np.median(areas)) if areas.size else None,
        "max_area": float(np.max(areas)) if areas.size else None,
        "missed": len(missed),
        "missed_with_assumptions_met": sum(1 for s, _ in missed if s.assumption_violated is False),
    }
    return scores, summary
