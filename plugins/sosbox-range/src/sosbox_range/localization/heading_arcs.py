"""The headings a box of positions leaves to each range, and the most ranges one heading meets.

At an epoch with the unknown pose ``(x, theta)``, a range ``r_j`` to the
beacon ``b_j`` with the odometry displacement ``Delta_j`` (the robot's frame,
:mod:`~sosbox_range.localization.relative_odometry`) and the band ``e_j``
(``E`` plus the displacement's error bound and the beacon's and the scale's
slack) holds at the pose when

    lo_j <= |x + R(theta) Delta_j - b_j| <= hi_j,    lo_j = max(r_j - e_j, 0),  hi_j = r_j + e_j.

**A box of positions.**  Every point of a box ``P`` lies within its half
diagonal ``rho`` of its centre ``c``, so with ``v = c - b_j`` some point of
``P`` meets the range at ``theta`` only if

    max(lo_j - rho, 0) <= |v + R(theta) Delta_j| <= hi_j + rho.

With ``|v + R(theta) Delta|^2 = |v|^2 + |Delta|^2 + 2 |v| |Delta| cos(theta +
alpha - beta)`` (``alpha``, ``beta`` the angles of ``Delta`` and ``v``) this
is ``cos(gamma) in [c_lo, c_hi]``, ``gamma = theta + alpha - beta``: the
headings of at most two arcs, in closed form (:func:`range_arcs`).  A range
with ``Delta = 0`` does not depend on ``theta``: it holds at every heading or
at none, by the exact distance from the box to the beacon (the separable test
of the heading-free search).

**The most ranges one heading meets** (:func:`deepest`).  A point ``(x, theta)``
of ``P x [0, 2 pi)`` meets range ``j`` only if ``theta`` lies in ``j``'s arcs,
so the number of ranges any pose of ``P`` meets is at most the depth of the
arcs at ``theta`` (the number of ranges whose arcs contain it), and at most
its maximum over ``theta``: a sweep over the arcs' end points.  If that
maximum is below ``N - b``, every pose with its position in ``P`` violates
more than ``b`` ranges: the box can be discarded.  The heading is not split:
the sweep decides it exactly for the relaxed (disc) box.

**Rounding.**  The arcs are widened outward: the cosine interval by
``64 eps (|v|^2 + |Delta|^2 + hi^2) / (2 |v| |Delta|)`` (a bound of the rounding
of the few operations computing it, many times over), then each arc by
``1e-9`` rad (``acos``, ``atan2`` and the sums are within a few ulps); the
half diagonal is rounded up and the band's ends outward.  Ties of the sweep
count an arc's end as still open, which can only raise the depth.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

__all__ = ["ARC_MARGIN", "Arcs", "Ranges", "deepest", "deepest_heading", "range_arcs"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

#: Outward margin of every arc (radians).
ARC_MARGIN = 1e-9
_EPS = float(np.finfo(np.float64).eps)
_TWO_PI = 2 * np.pi
#: Sentinels of unused arc pieces: a start beyond every real end point, an end before it.
_NO_START, _NO_END = 7.5, 7.0


@dataclass(frozen=True)
class Arcs:
    """Per (box, range): the headings where the range may hold, as pieces on ``[0, 2 pi]``.

    ``full``: every heading (``(M, N)``); ``start``/``end``: ``(M, N, 4)`` closed
    pieces (unused ones hold the sentinels), none where the range holds at no
    heading or at every heading.
    """

    full: BoolArray
    start: FloatArray
    end: FloatArray


def _up(x: FloatArray) -> FloatArray:
    return np.asarray(np.nextafter(x, np.inf))


def _down(x: FloatArray) -> FloatArray:
    return np.asarray(np.nextafter(x, -np.inf))


def _box_distances(
    lo: FloatArray, hi: FloatArray, beacons: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The least and the greatest distance from each box ``(M, 2)`` to each beacon ``(N, 2)``,
    rounded down and up: ``(M, N)`` each."""
    below = lo[:, None, :] - beacons[None, :, :]
    above = beacons[None, :, :] - hi[:, None, :]
    gap = np.maximum(np.maximum(below, above), 0.0)
    far = np.maximum(np.abs(below), np.abs(above))
    near = np.sqrt(np.einsum("mnk,mnk->mn", gap, gap)) * (1 - 4 * _EPS)
    return np.asarray(near), _up(np.sqrt(np.einsum("mnk,mnk->mn", far, far)) * (1 + 4 * _EPS))


@dataclass(frozen=True)
class Ranges:
    """An epoch's ranges for :func:`range_arcs`: beacons ``b_j``, displacements ``Delta_j`` and
    the distance intervals ``[lo_j, hi_j]``, with what every call needs of them."""

    beacons: FloatArray
    offsets: FloatArray
    band_lo: FloatArray
    band_hi: FloatArray

    @cached_property
    def length(self) -> FloatArray:
        """``|Delta_j|``."""
        return np.asarray(np.hypot(self.offsets[:, 0], self.offsets[:, 1]))

    @cached_property
    def fixed(self) -> IntArray:
        """The ranges without a displacement."""
        return np.flatnonzero(~(self.length > 0))

    @cached_property
    def moving(self) -> IntArray:
        """The ranges with one."""
        return np.flatnonzero(self.length > 0)

    @cached_property
    def alpha(self) -> FloatArray:
        """The angles of the moving ranges' displacements."""
        move = self.moving
        return np.asarray(np.arctan2(self.offsets[move, 1], self.offsets[move, 0]))

    def __len__(self) -> int:
        return int(self.beacons.shape[0])


def range_arcs(lo: FloatArray, hi: FloatArray, ranges: Ranges) -> Arcs:
    """The headings at which each range may hold somewhere in each ``(M, 2)`` box ``[lo, hi]``."""
    M, N = lo.shape[0], len(ranges)
    start = np.full((M, N, 4), _NO_START)
    end = np.full((M, N, 4), _NO_END)
    full = np.zeros((M, N), dtype=bool)
    # Ranges without a displacement: the exact box distance, at every heading or none.
    fixed = ranges.fixed
    if fixed.size:
        near, far = _box_distances(lo, hi, ranges.beacons[fixed])
        full[:, fixed] = (near <= ranges.band_hi[fixed]) & (far >= ranges.band_lo[fixed])
    move = ranges.moving
    if move.size == 0:
        return Arcs(full, start, end)
    centre = (lo + hi) * 0.5
    rho = _up(np.hypot(hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1]) * 0.5 * (1 + 4 * _EPS))
    v = centre[:, None, :] - ranges.beacons[None, move, :]  # (M, n, 2)
    vn = np.hypot(v[..., 0], v[..., 1])
    d = ranges.length[move][None, :]
    inner = np.maximum(_down(ranges.band_lo[move][None, :] - rho[:, None]), 0.0)
    outer = _up(ranges.band_hi[move][None, :] + rho[:, None])
    a = vn * vn + d * d
    b = 2 * vn * d
    with np.errstate(divide="ignore", invalid="ignore"):
        slack = 64 * _EPS * (a + outer * outer) / b
        c_lo = (inner * inner - a) / b - slack
        c_hi = (outer * outer - a) / b + slack
    # |v| too small for the angle: |v + R Delta| spans [| |v| - d |, |v| + d] over the headings.
    tiny = ~(b > 1e-300) | ~np.isfinite(c_lo) | ~np.isfinite(c_hi)
    if tiny.any():
        reach_lo = _down(np.abs(vn - d)) * (1 - 4 * _EPS)
        reach_hi = _up(vn + d) * (1 + 4 * _EPS)
        tiny_ok = (reach_lo <= outer) & (reach_hi >= inner)
    else:
        tiny_ok = tiny
    every = (c_lo <= -1.0) & (c_hi >= 1.0)
    none = (c_hi < -1.0) | (c_lo > 1.0) | (c_lo > c_hi)
    partial = ~tiny & ~every & ~none
    box, rng = np.nonzero(partial)  # only these get arcs
    g1 = np.arccos(np.minimum(c_hi[box, rng], 1.0)) - ARC_MARGIN  # gamma in [g1, g2], [-g2, -g1]
    g2 = np.arccos(np.maximum(c_lo[box, rng], -1.0)) + ARC_MARGIN
    one = g1 <= 0.0  # [-g2, g2]
    other = g2 >= np.pi  # [g1, 2 pi - g1]
    both = one & other
    whole = np.where(tiny, tiny_ok, every)
    whole[box[both], rng[both]] = True
    full[:, move] = whole
    keep = ~both
    box, rng, g1, g2, one, other = box[keep], rng[keep], g1[keep], g2[keep], one[keep], other[keep]
    # theta = gamma - alpha + beta
    base = np.arctan2(v[box, rng, 1], v[box, rng, 0]) - ranges.alpha[rng]
    s1 = np.where(one, -g2, g1)
    e1 = np.where(one, g2, np.where(other, _TWO_PI - g1, g2))
    column = move[rng]
    two = ~one & ~other
    for k, (s, e, used) in enumerate(((s1, e1, None), (-g2, -g1, two))):
        first = np.mod(s + base - ARC_MARGIN, _TWO_PI)
        stop = first + (e - s) + 2 * ARC_MARGIN
        wraps = stop > _TWO_PI
        rows, cols, first, stop, wraps = (
            (box, column, first, stop, wraps)
            if used is None
            else (box[used], column[used], first[used], stop[used], wraps[used])
        )
        start[rows, cols, 2 * k] = first
        end[rows, cols, 2 * k] = np.minimum(stop, _TWO_PI)
        start[rows[wraps], cols[wraps], 2 * k + 1] = 0.0
        end[rows[wraps], cols[wraps], 2 * k + 1] = stop[wraps] - _TWO_PI
    return Arcs(full, start, end)


def deepest(arcs: Arcs) -> IntArray:
    """The most ranges one heading may meet, per box: ``(M,)``.

    The depth of closed pieces is largest at some piece's start ``s``: the
    pieces starting at or before ``s`` minus those ending before it, plus the
    ranges that hold at every heading.  Two pieces of one range never overlap
    (the arcs of a range are disjoint), so a depth counts ranges.
    """
    return deepest_heading(arcs)[0]


def deepest_heading(arcs: Arcs) -> tuple[IntArray, FloatArray]:
    """:func:`deepest`, and a heading inside the deepest segment of each box (``(M,)``, 0 where
    no piece starts: a depth of the full ranges only, at every heading)."""
    M = arcs.full.shape[0]
    start = arcs.start.reshape(M, -1)
    end = arcs.end.reshape(M, -1)
    K = start.shape[1]
    full = arcs.full.sum(axis=1).astype(np.int64)
    if K == 0:
        return full, np.zeros(M)
    s = np.sort(start, axis=1)
    e = np.sort(end, axis=1)
    offset = (np.arange(M, dtype=np.float64) * 8.0)[:, None]
    # Adding one offset to a row is monotone: it may turn "<" into a tie, never reverse it;
    # a tie counts a start (<=) and leaves an end open (<), so the depth can only rise.
    keys = (s + offset).ravel()
    ends = (e + offset).ravel()
    rows = np.arange(M)[:, None] * K
    starts_le = np.searchsorted(keys, keys, side="right").reshape(M, K) - rows
    ends_lt = np.searchsorted(ends, keys, side="left").reshape(M, K) - rows
    depth = np.where(s < _NO_START, starts_le - ends_lt, 0)
    best = np.argmax(depth, axis=1)
    at = np.arange(M)
    # the deepest segment runs from its start to the next end (the first end not before it)
    nxt = np.minimum(ends_lt[at, best], K - 1)
    heading = np.where(
        depth[at, best] > 0, (s[at, best] + np.minimum(e[at, nxt], _TWO_PI)) / 2, 0.0
    )
    return full + depth[at, best], np.asarray(heading, dtype=np.float64)
