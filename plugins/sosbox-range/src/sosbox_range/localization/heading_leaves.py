"""What the surviving leaves of a heading search say: their headings and their clusters.

* :func:`heading_set`: the headings at which some leaf may meet at least
  ``need`` ranges, as closed arcs (the union over the leaves of the sweep's
  segments of depth ``>= need``), and :func:`covering_arc`, the smallest arc
  holding them all (the complement of the widest gap);
* :func:`count_clusters`: the connected components of the leaves (boxes that
  touch or overlap, corners included), for the ``ok``/``ambiguous`` status.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox_range.localization.heading_arcs import Arcs

__all__ = ["count_clusters", "covering_arc", "heading_set"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
_TWO_PI = 2 * np.pi


def heading_set(arcs: Arcs, need: int) -> FloatArray:
    """``(k, 2)`` closed arcs ``[a, b]`` of ``[0, 2 pi]`` holding every heading at which some
    box meets ``need`` ranges (the whole circle as ``[[0, 2 pi]]``; none: ``(0, 2)``)."""
    M = arcs.full.shape[0]
    full = arcs.full.sum(axis=1)
    if np.any(full >= need):
        return np.array([[0.0, _TWO_PI]])
    start = arcs.start.reshape(M, -1)
    end = arcs.end.reshape(M, -1)
    K = start.shape[1]
    used_s, used_e = start <= _TWO_PI, end <= _TWO_PI
    rows = np.concatenate([np.nonzero(used_s)[0], np.nonzero(used_e)[0]])
    pos = np.concatenate([start[used_s], end[used_e]])
    step = np.concatenate(
        [np.ones(int(used_s.sum()), np.int64), -np.ones(int(used_e.sum()), np.int64)]
    )
    if K == 0 or rows.size == 0:
        return np.zeros((0, 2))
    # Within a row by position, a start before an end at a tie: the depth between them counts.
    order = np.lexsort((-step, pos, rows))
    rows, pos, step = rows[order], pos[order], step[order]
    cum = np.cumsum(step)
    first = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    before = np.repeat(cum[first] - step[first], np.diff(np.r_[first, rows.size]))
    depth = full[rows] + cum - before  # the depth just after each event
    deep = depth >= need
    # A deep segment opens at a deep event and closes at the row's next event.
    opens = np.flatnonzero(deep)
    closes = opens + 1
    return np.column_stack([pos[opens], pos[np.minimum(closes, rows.size - 1)]])


def covering_arc(arcs: FloatArray) -> tuple[float, float] | None:
    """The smallest arc ``(start, end)`` holding every arc of ``arcs`` (``start`` in
    ``[0, 2 pi)``, ``end >= start``, possibly beyond ``2 pi``); None for no arc."""
    if arcs.shape[0] == 0:
        return None
    order = np.argsort(arcs[:, 0], kind="stable")
    a, b = arcs[order, 0], np.maximum.accumulate(arcs[order, 1])
    # gaps between the union's pieces, and the one across 2 pi
    gaps = a[1:] - b[:-1]
    wrap = a[0] + _TWO_PI - b[-1]
    if gaps.size and gaps.max() > wrap:
        k = int(np.argmax(gaps))
        return float(a[k + 1]), float(b[k] + _TWO_PI)
    if wrap <= 0:
        return 0.0, _TWO_PI
    return float(a[0]), float(b[-1])


def count_clusters(lo: FloatArray, hi: FloatArray) -> int:
    """The number of connected components of the boxes ``[lo, hi]`` (touching corners join).

    Leaves of one size (a quad paving's) are cells of a grid: labelled on it
    with 8-connectivity; others by a union-find over touching pairs.
    """
    M = lo.shape[0]
    if M <= 1:
        return int(M)
    width = hi - lo
    w = width.max(axis=0)
    if np.all(np.abs(width - w) <= 1e-9 * w):
        from scipy.ndimage import label

        cell = np.rint((lo - lo.min(axis=0)) / w).astype(np.int64)
        grid = np.zeros(tuple(cell.max(axis=0) + 1), dtype=bool)
        grid[cell[:, 0], cell[:, 1]] = True
        return int(label(grid, structure=np.ones((3, 3), dtype=bool))[1])
    return _union_find(lo, hi)


def _union_find(lo: FloatArray, hi: FloatArray) -> int:
    M = lo.shape[0]
    tol = 1e-9 * float(np.max(hi - lo))
    parent = np.arange(M)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    order = np.argsort(lo[:, 0], kind="stable")
    lo, hi = lo[order], hi[order]
    for i in range(M):
        # the boxes starting (in x) before box i ends: a window of the sorted order
        stop = int(np.searchsorted(lo[:, 0], hi[i, 0] + tol, side="right"))
        j = np.arange(i + 1, stop)
        touch = np.all((lo[j] <= hi[i] + tol) & (lo[i] <= hi[j] + tol), axis=1)
        for k in j[touch]:
            ri, rk = root(i), root(int(k))
            if ri != rk:
                parent[rk] = ri
    return len({root(i) for i in range(M)})
