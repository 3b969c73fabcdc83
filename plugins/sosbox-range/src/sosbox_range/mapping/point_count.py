"""Violated ranges counted exactly at points: the witness side of the outlier bracket.

At a position ``x``, with ``d_i = |x - p_i|``:

* bounded model (band ``e``): range ``i`` is violated when ``|r_i - d_i| > e``;
* scale model (band ``e``, ``s`` in ``[s_lo, s_hi]``): the fewest ranges any
  ``s`` violates is ``N`` minus the largest number of the intervals
  ``[(d_i - e) / r_i, (d_i + e) / r_i]`` clipped to ``[s_lo, s_hi]`` that
  share a point, found by sweeping their end points; the middle of that
  deepest overlap is the witness scale.

The exact model (``e = 0``) has no such count: a point is consistent with a
range only on a circle.  No certificate is involved: these are witnesses
(a point and a scale that violate that many ranges), not proofs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox_range.models.range_models import BoundedError, RangeModel, ScaledRange

__all__ = ["CHUNK", "PointCounts", "counts_at", "has_witness"]

FloatArray = NDArray[np.float64]

#: Points counted at once (bounds the memory of the sweep: ``CHUNK x 2N`` entries).
CHUNK = 256


@dataclass(frozen=True)
class PointCounts:
    """Per point: the fewest violated ranges and the scale that attains it (NaN: no scale)."""

    counts: NDArray[np.int64]
    scales: FloatArray


def has_witness(model: RangeModel) -> bool:
    """Whether points of ``model`` can be counted (a band ``e > 0``, bounded or scaled)."""
    return isinstance(model, BoundedError | ScaledRange) and model.error_bound > 0


def counts_at(
    points: FloatArray,
    positions: FloatArray,
    ranges: FloatArray,
    model: RangeModel,
    bands: FloatArray | None = None,
) -> PointCounts:
    """The fewest ranges violated at each of the ``(M, dim)`` ``points`` under ``model``.

    ``bands``: a band per range instead of the model's ``e``.

    Raises
    ------
    ValueError
        For a model without a point witness (:func:`has_witness`).
    """
    if not has_witness(model):
        raise ValueError(f"the {model.name} model has no point witness")
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    pos = np.asarray(positions, dtype=np.float64)
    r = np.asarray(ranges, dtype=np.float64)
    e: FloatArray | float = model.error_bound if bands is None else np.asarray(bands, np.float64)
    counts = np.empty(pts.shape[0], dtype=np.int64)
    scales = np.full(pts.shape[0], np.nan)
    for start in range(0, pts.shape[0], CHUNK):
        chunk = slice(start, start + CHUNK)
        d = np.linalg.norm(pts[chunk, None, :] - pos[None, :, :], axis=2)
        if isinstance(model, ScaledRange):
            counts[chunk], scales[chunk] = _sweep(d, r, e, model.scale_interval)
        else:
            counts[chunk] = np.sum(np.abs(r[None, :] - d) > e, axis=1)
    return PointCounts(counts, scales)


def _sweep(
    d: FloatArray, r: FloatArray, e: FloatArray | float, scale: tuple[float, float]
) -> tuple[NDArray[np.int64], FloatArray]:
    """Per row of ``d``: ``N`` minus the deepest overlap of the scale intervals, and where.

    A zero range holds for every ``s`` when ``d <= e`` and for none otherwise.
    """
    n = r.size
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.where(r > 0, (d - e) / r, np.where(d <= e, -np.inf, np.inf))
        hi = np.where(r > 0, (d + e) / r, np.where(d <= e, np.inf, -np.inf))
    lo, hi = np.maximum(lo, scale[0]), np.minimum(hi, scale[1])
    valid = lo <= hi
    ends = np.concatenate([np.where(valid, lo, np.inf), np.where(valid, hi, np.inf)], axis=1)
    step = np.concatenate([valid, valid], axis=1).astype(np.int64)
    step[:, n:] *= -1
    order = np.lexsort((-step, ends), axis=-1)  # at a shared end point: open before close
    depth = np.cumsum(np.take_along_axis(step, order, axis=1), axis=1)
    deepest = depth.argmax(axis=1)
    rows = np.arange(d.shape[0])
    best = depth[rows, deepest]
    at = np.take_along_axis(ends, order, axis=1)
    # The deepest overlap spans from its last opening end to the next end: take its middle.
    following = at[rows, np.minimum(deepest + 1, 2 * n - 1)]
    where = (at[rows, deepest] + following) / 2
    return n - np.maximum(best, 0), np.where(best > 0, where, np.nan)
