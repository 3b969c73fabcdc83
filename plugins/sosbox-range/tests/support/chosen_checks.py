"""Brute-force references for the settings a beacon's data choose (``--error-bound auto``).

Used by ``tests/mapping/test_chosen_soundness.py`` and
``benchmarks/bench_chosen_soundness.py``.  Nothing here calls sosbox's own
counting (:mod:`sosbox_range.mapping.point_count`): the counts are computed
from the definition of the scale band, with a different algorithm.

Range ``i`` (robot ``p_i``, range ``r_i > 0``) holds at ``(x, s)`` when
``|s r_i - |x - p_i|| <= E``, that is when ``s`` lies in
``I_i = [(d_i - E) / r_i, (d_i + E) / r_i]`` (``d_i = |x - p_i|``).  The fewest
ranges any ``s`` of ``[s_lo, s_hi]`` violates is ``N`` minus the largest
number of the clipped ``I_i`` sharing a point; the deepest point of closed
intervals is one of their left ends, so it suffices to count at every
clipped left end (``O(N^2)`` per point, no sweep).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import LeafKind, Settings
from sosbox_range.mapping.choices import CHOOSABLE
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.models.range_models import ScaledRange

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "SCALE_INTERVAL",
    "Membership",
    "auto_options",
    "fewest_over_scale",
    "grid",
    "membership",
    "violated_at",
]

#: The CLI's default scale interval of ``--model scale``.
SCALE_INTERVAL = (0.8, 1.2)

#: Points whose ``O(N^2)`` counts are formed at once (bounds the memory).
_CHUNK = 64


def auto_options(settings: Settings | None = None, tighten: bool = True) -> MapOptions:
    """The options ``sosbox map --model scale --error-bound auto`` builds (cli/map_config.py).

    The band, the leaf size and the scale resolution chosen per beacon, the
    budget ``auto`` with ``K = 1``, the final tightening (``--no-tighten``:
    ``tighten=False``) and the point estimate.
    """
    return MapOptions(
        settings,
        model=ScaledRange(0.0, SCALE_INTERVAL, 0.002),
        auto_outliers=1.0,
        choose=frozenset(CHOOSABLE),
        tighten=tighten,
        point_estimate=True,
    )


def violated_at(
    points: FloatArray, scale: float, positions: FloatArray, ranges: FloatArray, e: float
) -> IntArray:
    """Per point ``x``: the ranges with ``|s r - |x - p|| > e`` at the one scale ``s``."""
    d = np.linalg.norm(points[:, None, :] - positions[None, :, :], axis=2)
    return np.asarray(np.sum(np.abs(scale * ranges[None, :] - d) > e, axis=1), dtype=np.int64)


def fewest_over_scale(
    points: FloatArray,
    positions: FloatArray,
    ranges: FloatArray,
    e: float,
    scale: tuple[float, float] = SCALE_INTERVAL,
) -> IntArray:
    """Per point ``x``: ``min`` over ``s`` in ``scale`` of the ranges ``s`` does not fit.

    Counted at every clipped left end of the intervals ``I_i`` (module
    docstring); ranges must be ``> 0``.
    """
    if np.any(ranges <= 0):
        raise ValueError("the brute force needs ranges > 0")
    n = ranges.size
    out = np.empty(points.shape[0], dtype=np.int64)
    for start in range(0, points.shape[0], _CHUNK):
        chunk = points[start : start + _CHUNK]
        d = np.linalg.norm(chunk[:, None, :] - positions[None, :, :], axis=2)
        lo = np.maximum((d - e) / ranges, scale[0])
        hi = np.minimum((d + e) / ranges, scale[1])
        # fits[m, j, i]: range i fits the scale lo[m, j] (the left end of range j).
        at = lo[:, :, None]
        fits = (lo[:, None, :] <= at) & (at <= hi[:, None, :])
        depth = np.where(lo <= hi, fits.sum(axis=2), 0)
        out[start : start + chunk.shape[0]] = n - depth.max(axis=1)
    return out


def grid(lo: FloatArray, hi: FloatArray, step: float) -> FloatArray:
    """The points of the grid of spacing ``step`` spanning ``[lo, hi]`` (corners included)."""
    axes = [np.arange(a, b + step / 2, step) for a, b in zip(lo, hi, strict=True)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


@dataclass(frozen=True)
class Membership:
    """Where points lie in a beacon's result, per point.

    ``in_leaf``: in a surviving (not dead-end) leaf, on the axes given (the
    position, or the position and ``s``); ``in_cluster``: in the hull of a
    cluster that is not a dead end (position axes).
    """

    in_leaf: NDArray[np.bool_]
    in_cluster: NDArray[np.bool_]


def membership(result: BeaconResult, points: FloatArray) -> Membership:
    """Whether each of the ``(M, k)`` ``points`` (``k = dim`` or ``dim + 1``) is kept by ``result``.

    Leaves are closed boxes; a point on a face is inside.
    """
    assert result.search is not None
    search = result.search
    k = points.shape[1]
    alive = search.leaf_kinds != LeafKind.DEAD_END
    lo, hi = search.leaves_lo[alive, :k], search.leaves_hi[alive, :k]
    in_leaf = np.zeros(points.shape[0], dtype=bool)
    for start in range(0, points.shape[0], _CHUNK):
        part = points[start : start + _CHUNK]
        held = np.all((lo[None] <= part[:, None, :]) & (part[:, None, :] <= hi[None]), axis=2)
        in_leaf[start : start + part.shape[0]] = np.any(held, axis=1)
    dim = result.dim
    in_cluster = np.zeros(points.shape[0], dtype=bool)
    for cluster, kind in zip(result.clusters, result.cluster_kinds, strict=True):
        if kind == LeafKind.DEAD_END.label:
            continue
        c_lo, c_hi = np.asarray(cluster.lo[:dim]), np.asarray(cluster.hi[:dim])
        in_cluster |= np.all((c_lo <= points[:, :dim]) & (points[:, :dim] <= c_hi), axis=1)
    return Membership(in_leaf, in_cluster)
