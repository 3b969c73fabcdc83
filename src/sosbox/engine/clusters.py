"""Connected components of a paving (boxes that touch or overlap).

Candidate pairs come from a uniform grid whose cell is the smallest leaf width
on each axis: two closed boxes that touch share a point, hence a cell both
cover.  Boxes covering more than ``_MAX_CELLS`` cells (a few large dead ends)
are compared with every box directly.  Each candidate pair is then checked
exactly, and the components come from :mod:`scipy.sparse.csgraph`.  The work is
near-linear in the number of boxes of a paving.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components as graph_components

from sosbox.core.box import FloatArray

__all__ = ["connected_components"]

IntArray = NDArray[np.int64]
_MAX_CELLS = 64


def _touch(
    lo: FloatArray, hi: FloatArray, a: IntArray, b: IntArray, tol: float
) -> NDArray[np.bool_]:
    return np.asarray(np.all((lo[b] <= hi[a] + tol) & (lo[a] <= hi[b] + tol), axis=1), dtype=bool)


def _grid_candidates(
    lo: FloatArray, hi: FloatArray, small: IntArray, tol: float
) -> tuple[IntArray, IntArray]:
    """Pairs of boxes among ``small`` that cover a common grid cell."""
    n = lo.shape[1]
    cell = np.maximum(np.min(hi[small] - lo[small], axis=0), tol)
    origin = np.min(lo[small], axis=0) - tol
    first = np.floor((lo[small] - tol - origin) / cell).astype(np.int64)
    last = np.floor((hi[small] + tol - origin) / cell).astype(np.int64)
    span = last - first + 1
    counts = np.prod(span, axis=1)
    owner = np.repeat(np.arange(small.size), counts)
    # Enumerate each box's cells: a mixed-radix counter over its spans.
    rank = np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
    extent = np.max(last, axis=0) + 1
    key = np.zeros(owner.size, dtype=np.int64)
    for k in range(n):
        digit = rank % span[owner, k]
        rank //= span[owner, k]
        key = key * int(extent[k]) + first[owner, k] + digit
    order = np.lexsort((owner, key))
    key, owner = key[order], owner[order]
    firsts, seconds = [], []
    for d in range(1, owner.size):
        same = key[d:] == key[:-d]
        if not same.any():
            break
        firsts.append(owner[:-d][same])
        seconds.append(owner[d:][same])
    if not firsts:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return small[np.concatenate(firsts)], small[np.concatenate(seconds)]


def connected_components(lo: FloatArray, hi: FloatArray, tol: float) -> IntArray:
    """Label boxes so that touching boxes (gap <= ``tol`` on every axis) share a label.

    Labels are ``0, 1, ...`` in order of each component's first box.
    """
    L = lo.shape[0]
    if L == 0:
        return np.zeros(0, dtype=np.int64)
    widths = hi - lo
    cell = np.maximum(np.min(widths, axis=0), tol)
    cells = np.prod(np.floor(widths / cell) + 2, axis=1)
    small = np.flatnonzero(cells <= _MAX_CELLS)
    large = np.flatnonzero(cells > _MAX_CELLS)
    pairs_a, pairs_b = [], []
    if small.size:
        a, b = _grid_candidates(lo, hi, small, tol)
        pairs_a.append(a)
        pairs_b.append(b)
    everyone = np.arange(L)
    for big in large:
        a = np.full(L, big)
        pairs_a.append(a)
        pairs_b.append(everyone)
    a = np.concatenate(pairs_a) if pairs_a else np.zeros(0, dtype=np.int64)
    b = np.concatenate(pairs_b) if pairs_b else np.zeros(0, dtype=np.int64)
    keep = _touch(lo, hi, a, b, tol)
    graph = coo_matrix((np.ones(int(keep.sum()), dtype=np.int8), (a[keep], b[keep])), shape=(L, L))
    _, raw = graph_components(graph, directed=False)
    _, first_index, inverse = np.unique(raw, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first_index))
    return np.asarray(rank[inverse], dtype=np.int64)
