"""Connected components of a paving (boxes that touch or overlap).

Candidate pairs come from a hierarchy of uniform grids.  In coordinates scaled
by the smallest box width on each axis, a box of size ``s`` (its largest scaled
width) has level ``floor(log2 s)`` and is registered in the grid of cell
``2^level``, where it covers at most 4 cells per axis.  Two closed boxes that
touch share a point, hence a cell of the coarser one's grid; so every pair is
found by comparing each level's boxes with the boxes of the same level and
with the smaller boxes that fall into the cells it occupies.  Candidates are
checked exactly and the components come from :mod:`scipy.sparse.csgraph`.
Memory and time stay near-linear in the number of boxes, whatever their mix of
sizes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components as graph_components

from sosbox.core.box import FloatArray

__all__ = ["connected_components"]

IntArray = NDArray[np.int64]
# Odd multipliers of a cell hash: equal cells get equal keys; a collision only
# adds a candidate pair, which the exact check then drops.
_HASH = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9, 0x27D4EB2F165667C5],
                 dtype=np.uint64)  # fmt: skip


def _cells(lo: FloatArray, hi: FloatArray, cell: float) -> tuple[NDArray[np.uint64], IntArray]:
    """Hash keys of the grid cells (side ``cell``) each box covers, with the box index."""
    n = lo.shape[1]
    # Half a cell of offset: dyadic box faces fall mid-cell, so a box spans 2 cells per axis.
    first = np.floor(lo / cell + 0.5).astype(np.int64)
    span = np.floor(hi / cell + 0.5).astype(np.int64) - first + 1
    counts = np.prod(span, axis=1)
    owner = np.repeat(np.arange(lo.shape[0]), counts)
    rank = np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
    key = np.zeros(owner.size, dtype=np.uint64)
    for k in range(n):
        digit = rank % span[owner, k]
        rank //= span[owner, k]
        coord = (first[owner, k] + digit).astype(np.uint64)
        key += coord * _HASH[k % _HASH.size] + np.uint64(k)
    return key, owner


def _sharing(
    keys_a: NDArray[np.uint64], own_a: IntArray, keys_b: NDArray[np.uint64], own_b: IntArray
) -> tuple[IntArray, IntArray]:
    """All ``(own_a[i], own_b[j])`` with ``keys_a[i] == keys_b[j]``."""
    order_a = np.argsort(keys_a, kind="stable")
    order_b = np.argsort(keys_b, kind="stable")
    ka, oa = keys_a[order_a], own_a[order_a]
    kb, ob = keys_b[order_b], own_b[order_b]
    start = np.searchsorted(kb, ka, side="left")
    count = np.searchsorted(kb, ka, side="right") - start
    a = np.repeat(oa, count)
    b = np.repeat(start, count) + np.arange(a.size) - np.repeat(np.cumsum(count) - count, count)
    return a, ob[b]


def _within(keys: NDArray[np.uint64], own: IntArray) -> tuple[IntArray, IntArray]:
    """All pairs of distinct entries with equal keys (groups are small: one level)."""
    order = np.argsort(keys, kind="stable")
    k, o = keys[order], own[order]
    firsts, seconds = [], []
    for d in range(1, k.size):
        same = k[d:] == k[:-d]
        if not same.any():
            break
        firsts.append(o[:-d][same])
        seconds.append(o[d:][same])
    if not firsts:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(firsts), np.concatenate(seconds)


def connected_components(lo: FloatArray, hi: FloatArray, tol: float) -> IntArray:
    """Label boxes so that touching boxes (gap <= ``tol`` on every axis) share a label.

    Labels are ``0, 1, ...`` in order of each component's first box.
    """
    L = lo.shape[0]
    if L == 0:
        return np.zeros(0, dtype=np.int64)
    unit = np.maximum(np.min(hi - lo, axis=0), max(tol, 1e-300))
    origin = np.min(lo, axis=0) - tol
    ulo = (lo - tol - origin) / unit
    uhi = (hi + tol - origin) / unit
    level = np.floor(np.log2(np.maximum(np.max((hi - lo) / unit, axis=1), 1.0))).astype(np.int64)
    firsts, seconds = [], []
    for lev in np.unique(level):
        cell = float(2.0**lev)
        coarse = np.flatnonzero(level == lev)
        keys, own = _cells(ulo[coarse], uhi[coarse], cell)
        a, b = _within(keys, coarse[own])
        firsts.append(a)
        seconds.append(b)
        finer = np.flatnonzero(level < lev)
        if finer.size:
            f_keys, f_own = _cells(ulo[finer], uhi[finer], cell)
            near = np.isin(f_keys, keys)
            a, b = _sharing(f_keys[near], finer[f_own[near]], keys, coarse[own])
            firsts.append(a)
            seconds.append(b)
    a = np.concatenate(firsts)
    b = np.concatenate(seconds)
    distinct = a != b
    a, b = a[distinct], b[distinct]
    touch = np.all((lo[b] <= hi[a] + tol) & (lo[a] <= hi[b] + tol), axis=1)
    graph = coo_matrix(
        (np.ones(int(touch.sum()), dtype=np.int8), (a[touch], b[touch])), shape=(L, L)
    )
    _, raw = graph_components(graph, directed=False)
    _, first_index, inverse = np.unique(raw, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first_index))
    return np.asarray(rank[inverse], dtype=np.int64)
