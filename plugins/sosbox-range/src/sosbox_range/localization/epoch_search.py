"""One epoch's certified box: the branch-and-prune search over the robot's position.

The epoch's ranges, each with its band ``E + slack`` (:mod:`epochs
<sosbox_range.localization.epochs>`), are the measurements of the range
bounded-error family (``range2d-bounded``; an unknown scale is folded into
the slack); the robot's position is the unknown.  The outlier budget is given
(a fraction) or chosen as in ``sosbox map``: ``c_hi + ceil(K sqrt(c_hi + 1))``,
``c_hi`` the fewest violated ranges counted at the best point of a grid over
the initial box (a witness: some point violates that many, so the fewest is
at most ``c_hi``).  Every point violating at most the budget lies in a
surviving leaf; the epoch's box is the hull of all of them (not of the best
cluster), so the box is what the tube contraction may intersect soundly.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import LeafKind, Settings, search
from sosbox_range.localization.epochs import Epoch
from sosbox_range.mapping.budget import fraction_for
from sosbox_range.mapping.point_count import counts_at
from sosbox_range.models.bounds import default_box
from sosbox_range.models.range_models import BoundedError

__all__ = ["GRID", "EpochBox", "search_epoch"]

FloatArray = NDArray[np.float64]

#: Points per axis of the witness grid (twice: over the box, then around its best point).
GRID = 33


@dataclass(frozen=True)
class EpochBox:
    """The certified box of one epoch (None: no point meets the budget) and its counts."""

    t: float
    lo: tuple[float, ...] | None
    hi: tuple[float, ...] | None
    n_ranges: int
    tolerated: int
    c_hi: int | None
    clusters: int
    status: str
    witness: tuple[float, ...] | None
    cpu: float


def _reach(ranges: FloatArray, bands: FloatArray) -> FloatArray:
    """``r + e`` per range, rounded up: no consistent point is farther from the beacon."""
    return np.asarray(np.nextafter(ranges + bands, np.inf))


def _witness(
    epoch: Epoch,
    model: BoundedError,
    bands: FloatArray,
    box: tuple[FloatArray, FloatArray],
) -> tuple[int, FloatArray]:
    """The fewest violated ranges at the best point of two grids, and that point."""
    lo, hi = box
    best_count, best = None, (lo + hi) / 2
    for _ in range(2):
        axes = [np.linspace(a, b, GRID) for a, b in zip(lo, hi, strict=True)]
        points = np.stack([m.ravel() for m in np.meshgrid(*axes, indexing="ij")], axis=1)
        counted = counts_at(points, epoch.centres, epoch.ranges, model, bands=bands)
        k = int(np.argmin(counted.counts))
        if best_count is None or counted.counts[k] < best_count:
            best_count, best = int(counted.counts[k]), points[k]
        step = (hi - lo) / (GRID - 1)
        lo, hi = best - 2 * step, best + 2 * step
    assert best_count is not None
    return best_count, best


def search_epoch(
    epoch: Epoch,
    model: BoundedError,
    settings: Settings,
    auto_k: float | None,
) -> EpochBox:
    """The box of ``epoch``: every position within the budget of its ranges lies in it.

    ``auto_k`` None: the budget is ``settings.outlier_fraction`` of the
    epoch's ranges; else ``c_hi + ceil(K sqrt(c_hi + 1))`` (capped so that
    ``dim + 1`` ranges hold).
    """
    started = time.process_time()
    dim = epoch.centres.shape[1] if len(epoch) else 2
    n = len(epoch)
    if n < dim + 1:
        return EpochBox(epoch.t, None, None, n, 0, None, 0, "too_few", None, 0.0)
    bands = model.error_bound + epoch.slack
    reach = _reach(epoch.ranges, bands)
    most = n - (dim + 1)
    c_hi, witness = None, None
    if auto_k is None:
        tolerated = min(math.floor(settings.outlier_fraction * n), most)
    else:
        wide = default_box(epoch.centres, reach, most)
        c_hi, point = _witness(epoch, model, bands, wide)
        witness = tuple(float(v) for v in point)
        tolerated = min(c_hi + math.ceil(auto_k * math.sqrt(c_hi + 1)), most)
    box = default_box(epoch.centres, reach, tolerated)
    params = model.parameters(epoch.centres, epoch.ranges, bands=bands)
    run = replace(settings, outlier_fraction=fraction_for(tolerated, n))
    result = search(model.family(dim), params, box, settings=run)
    alive = result.leaf_kinds != LeafKind.DEAD_END
    cpu = time.process_time() - started
    if not np.any(alive):
        return EpochBox(epoch.t, None, None, n, tolerated, c_hi, 0, "empty", witness, cpu)
    lo = result.leaves_lo[alive].min(axis=0)
    hi = result.leaves_hi[alive].max(axis=0)
    unfinished = bool(np.any(result.leaf_kinds == LeafKind.UNFINISHED))
    status = "unfinished" if unfinished else ("ok" if len(result.clusters) <= 1 else "ambiguous")
    return EpochBox(
        epoch.t,
        tuple(float(v) for v in lo[:dim]),
        tuple(float(v) for v in hi[:dim]),
        n,
        tolerated,
        c_hi,
        len(result.clusters),
        status,
        witness,
        cpu,
    )
