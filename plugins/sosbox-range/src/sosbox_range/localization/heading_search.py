"""One epoch's certified box with the heading unknown: a branch and prune over the position.

The epoch's ranges, each with its odometry displacement in the robot's
frame and its band (:class:`HeadingEpoch`), constrain the pose ``(x,
theta)``.  The search splits boxes of positions only (quad split, as the
heading-free search); for each box the headings are decided exactly by the
sweep of :mod:`~sosbox_range.localization.heading_arcs`: the box is discarded
when at every heading more than ``b`` ranges are violated everywhere on it.
Boxes reaching ``min_size`` that survive are the leaves; the epoch's box is
the hull of all of them (not of the best cluster), and its heading set the
union of the leaves' headings where at least ``N - b`` ranges may hold.

The budget ``b`` is given (a fraction) or chosen by the heading-free
search's rule, ``c_hi + ceil(K sqrt(c_hi + 1))`` with ``c_hi`` a witness
count (some pose violates that many ranges, counted exactly).  The witnesses
are the centres of the leaves, each with the heading of its deepest sweep
segment: for ``c = 0, 1, 2, ...`` the search with the budget of ``c`` runs
until its leaves hold a centre violating at most ``c`` ranges (``c_hi`` is
that count, and the leaves are cut down to its budget: see
``_Leaves.tightened``).  A search without leaves proves that every pose
violates more than its budget, so ``c`` jumps past it.

**The guarantee.**  Every pose ``(x, theta)`` violating at most ``b`` of the
epoch's ranges (with their bands) has ``x`` in the box and ``theta`` in the
heading set: a box holding ``x`` is never discarded, since at ``theta`` at
least ``N - b`` ranges' arcs contain ``theta``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from sosbox_range.localization.epochs import Anchor, anchored_ranges
from sosbox_range.localization.heading_arcs import (
    Arcs,
    Ranges,
    deepest,
    deepest_heading,
    range_arcs,
)
from sosbox_range.localization.heading_leaves import count_clusters, covering_arc, heading_set
from sosbox_range.localization.relative_odometry import RelativeOdometry
from sosbox_range.models.bounds import default_box

__all__ = ["HeadingBox", "HeadingEpoch", "heading_epochs_of", "heading_search"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Most boxes a search evaluates before it stops (the box then holds every undecided one).
MAX_BOXES = 2_000_000


@dataclass(frozen=True)
class HeadingEpoch:
    """The ranges of one epoch's window with their displacements ``Delta`` and bands.

    ``bands`` is the half-width ``e_j`` of each range's band: ``E`` plus the
    displacement's error bound, the beacon's radius and the scale's fold.
    """

    t: float
    beacon_ids: tuple[str, ...]
    centres: FloatArray
    ranges: FloatArray
    offsets: FloatArray
    bands: FloatArray
    times: FloatArray

    def __len__(self) -> int:
        return int(self.ranges.size)

    @cached_property
    def band_lo(self) -> FloatArray:
        """``max(r - e, 0)``, rounded down."""
        return np.maximum(np.nextafter(self.ranges - self.bands, -np.inf), 0.0)

    @cached_property
    def band_hi(self) -> FloatArray:
        """``r + e``, rounded up."""
        return np.asarray(np.nextafter(self.ranges + self.bands, np.inf))

    @cached_property
    def arc_ranges(self) -> Ranges:
        """The ranges as :func:`~sosbox_range.localization.heading_arcs.range_arcs` takes them."""
        return Ranges(self.centres, self.offsets, self.band_lo, self.band_hi)


@dataclass(frozen=True)
class HeadingBox:
    """The certified box of one epoch, its heading set and its counts.

    The fields of :class:`~sosbox_range.localization.epoch_search.EpochBox`,
    plus ``witness_heading`` (the witness pose's heading), ``heading``: the
    smallest arc ``(start, end)`` (radians, ``start`` in ``[0, 2 pi)``, ``end >=
    start``) holding every heading of the surviving leaves (None without a
    box), and ``boxes``, the boxes evaluated.
    """

    t: float
    lo: tuple[float, ...] | None
    hi: tuple[float, ...] | None
    n_ranges: int
    tolerated: int
    c_hi: int | None
    clusters: int
    status: str
    witness: tuple[float, ...] | None
    witness_heading: float | None
    cpu: float
    heading: tuple[float, float] | None
    boxes: int


def heading_epochs_of(
    times: FloatArray,
    beacon_ids: Sequence[str],
    ranges: FloatArray,
    anchors: Mapping[str, Anchor],
    odometry: RelativeOdometry,
    error_bound: float,
    window: float,
    at: FloatArray,
    scale: tuple[float, float] | None = None,
) -> list[HeadingEpoch]:
    """The epoch at each time of ``at``: the window's ranges with displacements and bands.

    A range outside the odometry's span is left out (its bound is unknown).
    """
    t, ids, r, centres, radii = anchored_ranges(times, beacon_ids, ranges, anchors, scale)
    out = []
    for t0 in np.asarray(at, dtype=np.float64):
        lo = int(np.searchsorted(t, t0 - window, side="left"))
        hi = int(np.searchsorted(t, t0 + window, side="right"))
        span = slice(lo, hi)
        offsets, bound = odometry.displacement(float(t0), t[span])
        keep = np.isfinite(bound)
        bands = np.nextafter(error_bound + bound[keep] + radii[span][keep], np.inf)
        out.append(
            HeadingEpoch(
                float(t0),
                tuple(i for i, k in zip(ids[span], keep, strict=True) if k),
                centres[span][keep],
                r[span][keep],
                offsets[keep],
                bands,
                t[span][keep],
            )
        )
    return out


def pose_counts(epoch: HeadingEpoch, points: FloatArray, headings: FloatArray) -> IntArray:
    """The ranges the poses ``(points[k], headings[k])`` violate, counted exactly (no margin)."""
    c, s = np.cos(headings), np.sin(headings)
    dx, dy = epoch.offsets[:, 0], epoch.offsets[:, 1]
    gx = points[:, 0, None] + c[:, None] * dx - s[:, None] * dy - epoch.centres[:, 0]
    gy = points[:, 1, None] + s[:, None] * dx + c[:, None] * dy - epoch.centres[:, 1]
    d = np.hypot(gx, gy)
    violated = (d < epoch.band_lo) | (d > epoch.band_hi)
    return np.asarray(violated.sum(axis=1), dtype=np.int64)


def best_poses(epoch: HeadingEpoch, points: FloatArray) -> tuple[IntArray, FloatArray]:
    """Per point, a heading from the sweep and the exact count of the pose there."""
    arcs = range_arcs(points, points, epoch.arc_ranges)
    _, heading = deepest_heading(arcs)
    return pose_counts(epoch, points, heading), heading


def _initial_box(epoch: HeadingEpoch, tolerated: int) -> tuple[FloatArray, FloatArray]:
    """A box holding every position within the budget: ``|x - b| <= hi + |Delta|``."""
    shift = np.hypot(epoch.offsets[:, 0], epoch.offsets[:, 1])
    reach = np.nextafter(np.nextafter(epoch.band_hi + shift, np.inf) * (1 + 1e-15), np.inf)
    return default_box(epoch.centres, reach, tolerated)


def _split(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Each box into its four quarters."""
    mid = (lo + hi) * 0.5
    out_lo, out_hi = [], []
    for kx in (0, 1):
        for ky in (0, 1):
            out_lo.append(
                np.column_stack(
                    [np.where(kx, mid[:, 0], lo[:, 0]), np.where(ky, mid[:, 1], lo[:, 1])]
                )
            )
            out_hi.append(
                np.column_stack(
                    [np.where(kx, hi[:, 0], mid[:, 0]), np.where(ky, hi[:, 1], mid[:, 1])]
                )
            )
    return np.concatenate(out_lo), np.concatenate(out_hi)


def search_boxes(
    epoch: HeadingEpoch, lo: FloatArray, hi: FloatArray, need: int, min_size: float
) -> tuple[FloatArray, FloatArray, int, bool]:
    """The surviving leaves of the branch and prune from ``[lo, hi]``, the boxes evaluated and
    whether the search stopped at :data:`MAX_BOXES` (the open boxes are then leaves too)."""
    boxes_lo, boxes_hi = lo[None, :], hi[None, :]
    leaves_lo, leaves_hi = [], []
    evaluated = 0
    while boxes_lo.shape[0]:
        evaluated += boxes_lo.shape[0]
        arcs = range_arcs(boxes_lo, boxes_hi, epoch.arc_ranges)
        alive = deepest(arcs) >= need
        boxes_lo, boxes_hi = boxes_lo[alive], boxes_hi[alive]
        size = np.prod(boxes_hi - boxes_lo, axis=1)
        done = size <= min_size
        leaves_lo.append(boxes_lo[done])
        leaves_hi.append(boxes_hi[done])
        boxes_lo, boxes_hi = boxes_lo[~done], boxes_hi[~done]
        if evaluated + 4 * boxes_lo.shape[0] > MAX_BOXES:
            leaves_lo.append(boxes_lo)
            leaves_hi.append(boxes_hi)
            return np.concatenate(leaves_lo), np.concatenate(leaves_hi), evaluated, True
        boxes_lo, boxes_hi = _split(boxes_lo, boxes_hi)
    return np.concatenate(leaves_lo), np.concatenate(leaves_hi), evaluated, False


@dataclass(frozen=True)
class _Leaves:
    """The surviving leaves of a search, their arcs, the boxes evaluated, whether it stopped."""

    lo: FloatArray
    hi: FloatArray
    arcs: Arcs
    evaluated: int
    stopped: bool

    def tightened(self, epoch: HeadingEpoch, tolerated: int) -> _Leaves:
        """The leaves of the same search with a lower budget.

        The depth can only fall from a box to its sub-boxes (a sub-box's disc
        lies in its parent's, and a box's distances to a beacon span less),
        so the leaves the lower budget's search would keep are the leaves
        here whose own depth meets it, clipped to its (smaller) initial box.
        """
        lo, hi = _initial_box(epoch, tolerated)
        keep = (deepest(self.arcs) >= len(epoch) - tolerated) & np.all(
            (self.lo <= hi) & (self.hi >= lo), axis=1
        )
        leaves_lo, leaves_hi = np.maximum(self.lo[keep], lo), np.minimum(self.hi[keep], hi)
        return _Leaves(
            leaves_lo, leaves_hi, _arcs(epoch, leaves_lo, leaves_hi), self.evaluated, self.stopped
        )


def _arcs(epoch: HeadingEpoch, lo: FloatArray, hi: FloatArray) -> Arcs:
    return range_arcs(lo, hi, epoch.arc_ranges)


def _searched(epoch: HeadingEpoch, tolerated: int, min_size: float, before: int = 0) -> _Leaves:
    """The leaves of the search with the budget ``tolerated`` (``before``: boxes evaluated by
    earlier searches of the epoch, added to the count)."""
    lo, hi = _initial_box(epoch, tolerated)
    leaves_lo, leaves_hi, evaluated, stopped = search_boxes(
        epoch, lo, hi, len(epoch) - tolerated, min_size
    )
    return _Leaves(
        leaves_lo, leaves_hi, _arcs(epoch, leaves_lo, leaves_hi), before + evaluated, stopped
    )


def _best_centre(epoch: HeadingEpoch, leaves: _Leaves) -> tuple[int | None, FloatArray | None]:
    """The fewest violated ranges at a leaf's centre (with its best heading), and that pose."""
    if leaves.lo.shape[0] == 0:
        return None, None
    centres = (leaves.lo + leaves.hi) / 2
    counts, headings = best_poses(epoch, centres)
    k = int(np.argmin(counts))
    return int(counts[k]), np.r_[centres[k], headings[k]]


def heading_search(
    epoch: HeadingEpoch,
    min_size: float,
    auto_k: float | None,
    outlier_fraction: float = 0.0,
) -> HeadingBox:
    """The box of ``epoch``: every position within the budget of its ranges lies in it.

    ``auto_k`` None: the budget is ``outlier_fraction`` of the epoch's
    ranges; else ``c_hi + ceil(K sqrt(c_hi + 1))``; capped so that 3 ranges
    hold (as the heading-free search).
    """
    started = time.process_time()
    n = len(epoch)
    if n < 3:
        return HeadingBox(epoch.t, None, None, n, 0, None, 0, "too_few", None, None, 0.0, None, 0)
    most = n - 3
    c_hi, pose = None, None

    def budget(count: int) -> int:
        assert auto_k is not None
        return min(count + math.ceil(auto_k * math.sqrt(count + 1)), most)

    if auto_k is None:
        tolerated = min(math.floor(outlier_fraction * n + 1e-9), most)
        leaves = _searched(epoch, tolerated, min_size)
    else:
        # The budgets of c = 0, 1, 2, ... in turn, until the best witness so far (a leaf's
        # centre) violates at most c; a search without leaves proves c_hi > its budget.
        c, evaluated = 0, 0
        while True:
            tolerated = budget(c)
            leaves = _searched(epoch, tolerated, min_size, evaluated)
            evaluated = leaves.evaluated
            count, centre = _best_centre(epoch, leaves)
            if count is not None and centre is not None and (c_hi is None or count < c_hi):
                c_hi, pose = count, centre
            if c_hi is not None and (c_hi <= c or tolerated >= most):
                if budget(c_hi) < tolerated:
                    tolerated = budget(c_hi)
                    leaves = leaves.tightened(epoch, tolerated)
                break
            if tolerated >= most:
                break
            c = c + 1 if count is not None else tolerated + 1
    leaves_lo, leaves_hi, arcs = leaves.lo, leaves.hi, leaves.arcs
    evaluated, stopped = leaves.evaluated, leaves.stopped
    witness = None if pose is None else (float(pose[0]), float(pose[1]))
    witness_heading = None if pose is None else float(pose[2])
    if leaves_lo.shape[0] == 0:
        cpu = time.process_time() - started
        return HeadingBox(
            epoch.t,
            None,
            None,
            n,
            tolerated,
            c_hi,
            0,
            "empty",
            witness,
            witness_heading,
            cpu,
            None,
            evaluated,
        )
    heading = covering_arc(heading_set(arcs, n - tolerated))
    clusters = count_clusters(leaves_lo, leaves_hi)
    status = "unfinished" if stopped else ("ok" if clusters <= 1 else "ambiguous")
    cpu = time.process_time() - started
    return HeadingBox(
        epoch.t,
        tuple(float(v) for v in leaves_lo.min(axis=0)),
        tuple(float(v) for v in leaves_hi.max(axis=0)),
        n,
        tolerated,
        c_hi,
        clusters,
        status,
        witness,
        witness_heading,
        cpu,
        heading,
        evaluated,
    )
