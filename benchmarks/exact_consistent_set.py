"""An independent reference for the scale model: the consistent set on a grid, by brute force.

For a position ``x`` the fewest ranges any scale ``s`` in ``[s_lo, s_hi]``
violates is ``N`` minus the largest number of the intervals
``[(d_i - E) / r_i, (d_i + E) / r_i]`` (clipped to ``[s_lo, s_hi]``,
``d_i = |x - p_i|``) that share a point, found by sweeping their end points.
No SOS certificate and no sosbox search is involved; the grid is evaluated at
points only, so its hull is a lower estimate of the exact set's hull (at the
grid step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Grid points evaluated at once (bounds the sweep's memory).
_CHUNK = 256


def fewest_violations(
    points: FloatArray,
    positions: FloatArray,
    ranges: FloatArray,
    error_bound: float,
    scale: tuple[float, float],
) -> NDArray[np.int64]:
    """``min over s in scale`` of the ranges with ``|s r - |x - p|| > E``, per point ``x``."""
    n = ranges.size
    out = np.empty(points.shape[0], dtype=np.int64)
    for start in range(0, points.shape[0], _CHUNK):
        chunk = points[start : start + _CHUNK]
        d = np.linalg.norm(chunk[:, None, :] - positions[None, :, :], axis=2)
        lo = np.maximum((d - error_bound) / ranges, scale[0])
        hi = np.minimum((d + error_bound) / ranges, scale[1])
        valid = lo <= hi
        ends = np.concatenate([np.where(valid, lo, np.inf), np.where(valid, hi, np.inf)], axis=1)
        step = np.concatenate([valid, valid], axis=1).astype(np.int64)
        step[:, n:] *= -1
        order = np.lexsort((-step, ends), axis=-1)  # at a shared end point: open before close
        depth = np.cumsum(np.take_along_axis(step, order, axis=1), axis=1).max(axis=1)
        out[start : start + chunk.shape[0]] = n - depth
    return out


@dataclass(frozen=True)
class GridSet:
    """The grid points with at most ``tolerated`` violations: their hull and the fewest count."""

    fewest: int
    tolerated: int
    area: float
    centre: tuple[float, ...]
    at_window_edge: bool


def consistent_hull(
    positions: FloatArray,
    ranges: FloatArray,
    error_bound: float,
    scale: tuple[float, float],
    centre: FloatArray,
    half_width: float,
    step: float,
    tolerated: int | None = None,
    k: float = 4.0,
) -> GridSet:
    """The hull of the grid points with at most ``tolerated`` violated ranges.

    The grid spans ``centre +- half_width`` at ``step``.  ``tolerated`` None:
    the data-tuned rule ``c + ceil(k sqrt(c + 1))`` with ``c`` the grid's fewest
    violations (close to the exact minimum, which sosbox bounds from below).
    Each hull side is widened by one ``step`` (a grid cell per point).
    """
    axis = np.arange(-half_width, half_width + step / 2, step)
    mesh = np.meshgrid(*(c + axis for c in centre), indexing="ij")
    points = np.stack([m.ravel() for m in mesh], axis=1)
    counts = fewest_violations(points, positions, ranges, error_bound, scale)
    fewest = int(counts.min())
    budget = fewest + math.ceil(k * math.sqrt(fewest + 1)) if tolerated is None else tolerated
    kept = points[counts <= budget]
    if kept.size == 0:
        return GridSet(fewest, budget, 0.0, tuple(centre), False)
    lo, hi = kept.min(axis=0) - step / 2, kept.max(axis=0) + step / 2
    edge = bool(np.any(np.abs(kept - centre).max(axis=0) >= half_width - step / 2))
    return GridSet(fewest, budget, float(np.prod(hi - lo)), tuple((lo + hi) / 2), edge)
