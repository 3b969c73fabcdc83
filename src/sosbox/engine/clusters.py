"""Connected components of a paving (boxes that touch or overlap).

Two boxes touch when the gap between them is at most ``tol`` on every axis.
The work is bounded by the number of boxes even where ``tol`` dwarfs them
(tiny leaves in a huge initial box), in three steps:

1. *Groups.*  Boxes whose lower corners fall in one cell of a grid of side
   ``tol / 2`` touch (the corners are less than ``tol`` apart on every axis),
   so each group is joined to its first box by one checked edge.
2. *Candidates.*  Touching boxes have touching group hulls.  Candidate hull
   pairs come from a hierarchy of uniform grids: in coordinates scaled by the
   smallest hull width on each axis (at least ``tol``), a hull of size ``s``
   (its largest scaled width) has level ``floor(log2 s)`` and is registered
   in the grid of cell ``2^level``, where it covers at most 4 cells per axis.
   Two closed hulls that touch share a point, hence a cell of the coarser
   one's grid; so every pair is found by comparing each level's hulls with
   the hulls of the same level and with the smaller ones that fall into the
   cells it occupies.  A cell holds boundedly many hulls: groups of one cell
   of side ``tol / 2`` do not share it, and levels keep large hulls apart.
3. *Links.*  A candidate pair of groups is linked as soon as one pair of
   their boxes touches: first boxes first, then the remaining box pairs in
   chunks of bounded size, skipping groups already linked.

Every edge is checked exactly and the components come from a union-find by
hooking and pointer jumping (:func:`_roots`), so the result is the exact
component structure of the touching relation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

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


#: Box pairs checked at once in the link step (bounds its memory).
_PAIR_CHUNK = 1 << 20
#: Candidate group pairs with more box pairs than this get a dual-tree search.
_SMALL_LINK = 4096
#: Fine-cell indices stay far below float64 resolution, so rounding cannot merge far corners.
_MAX_FINE_INDEX = 2.0**40


def _touching(
    lo: FloatArray, hi: FloatArray, a: IntArray, b: IntArray, tol: float
) -> NDArray[np.bool_]:
    """Whether boxes ``a[i]`` and ``b[i]`` are at most ``tol`` apart on every axis."""
    return np.asarray(np.all((lo[b] <= hi[a] + tol) & (lo[a] <= hi[b] + tol), axis=1))


def _first_boxes(group: IntArray) -> IntArray:
    """Index of the first box of each group ``0, 1, ...``."""
    _, first = np.unique(group, return_index=True)
    return np.asarray(first, dtype=np.int64)


def _groups(lo: FloatArray, hi: FloatArray, tol: float) -> IntArray:
    """Group of each box: boxes whose lower corners share a cell of side ``tol / 2``.

    Every box touches its group's first box (checked; a box that rounding
    would betray gets a group of its own).  Without room for such cells
    (``tol`` zero or tiny against the extent), every box is its own group.
    """
    L = lo.shape[0]
    side = tol / 2
    extent = np.max(lo, axis=0) - np.min(lo, axis=0)
    if not (side > 0 and np.all(extent / side < _MAX_FINE_INDEX)):
        return np.arange(L, dtype=np.int64)
    cells = np.floor((lo - np.min(lo, axis=0)) / side).astype(np.int64)
    order = np.lexsort(cells.T[::-1])
    ordered = cells[order]
    starts = np.r_[True, np.any(ordered[1:] != ordered[:-1], axis=1)]
    group = np.empty(L, dtype=np.int64)
    group[order] = np.cumsum(starts) - 1
    loose = ~_touching(lo, hi, np.arange(L), _first_boxes(group)[group], tol)
    group[loose] = int(group.max()) + 1 + np.arange(int(loose.sum()))
    return group


def _unit(lo: FloatArray, hi: FloatArray, tol: float) -> FloatArray:
    """Grid unit per axis: the smallest box width, at least ``tol``.

    Zero widths (points) and tiny units against the extent fall back to a
    coarser unit: any unit keeps the pairing complete, and this one keeps
    cell indices within int64.
    """
    width = hi - lo
    smallest = np.min(np.where(width > 0, width, np.inf), axis=0)
    extent = np.max(hi, axis=0) - np.min(lo, axis=0) + 2 * tol
    unit = np.maximum(np.minimum(smallest, extent), tol)
    return np.asarray(np.maximum(unit, np.maximum(extent * 2.0**-40, 1e-300)), dtype=np.float64)


def _candidate_pairs(lo: FloatArray, hi: FloatArray, tol: float) -> tuple[IntArray, IntArray]:
    """Every pair ``a < b`` of touching boxes, once, from the grid hierarchy."""
    a, b = _touching_pairs(lo, hi, tol)
    pairs = np.unique(a * np.int64(lo.shape[0]) + b)
    return pairs // lo.shape[0], pairs % lo.shape[0]


def _touching_pairs(lo: FloatArray, hi: FloatArray, tol: float) -> tuple[IntArray, IntArray]:
    """Pairs ``a < b`` of touching boxes from the grid hierarchy, each at least once."""
    unit = _unit(lo, hi, tol)
    origin = np.min(lo, axis=0) - tol
    ulo = (lo - tol - origin) / unit
    uhi = (hi + tol - origin) / unit
    level = np.floor(np.log2(np.maximum(np.max((hi - lo) / unit, axis=1), 1.0))).astype(np.int64)
    firsts, seconds = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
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
    a, b = np.minimum(a, b), np.maximum(a, b)
    keep = (a != b) & _touching(lo, hi, a, b, tol)
    return a[keep], b[keep]


def _roots(size: int, a: IntArray, b: IntArray) -> IntArray:
    """The smallest node of each node's connected component, for the edges ``(a[i], b[i])``.

    Hooking and shortcutting (as in Shiloach and Vishkin's algorithm): every
    node points to a node no larger than itself, so the pointers form a
    forest; each round hooks, for every edge joining two trees, the larger
    root onto the smaller, then jumps pointers until each node points to its
    root.  Rounds end when no edge joins two trees: each tree is then a
    component, and its root its smallest node (no root is ever hooked onto
    a larger one).
    """
    parent = np.arange(size, dtype=np.int64)
    while True:
        ra, rb = parent[a], parent[b]
        apart = ra != rb
        if not apart.any():
            return parent
        low, high = np.minimum(ra[apart], rb[apart]), np.maximum(ra[apart], rb[apart])
        np.minimum.at(parent, high, low)
        while True:
            jumped = parent[parent]
            if np.array_equal(jumped, parent):
                break
            parent = jumped


def _merge(labels: IntArray, a: IntArray, b: IntArray) -> IntArray:
    """``labels`` with the labels of ``a[i]`` and ``b[i]`` merged (labels index nodes)."""
    roots = _roots(labels.size, np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64))
    return roots[labels]


def _link(
    lo: FloatArray, hi: FloatArray, tol: float, group: IntArray, ga: IntArray, gb: IntArray
) -> IntArray:
    """Component of each group, linking candidate group pairs that have a touching box pair.

    First boxes go first (in a dense region they link almost every
    candidate), then all box pairs of small candidates in chunks of
    ``_PAIR_CHUNK``, then the large candidates one by one.
    """
    members = np.argsort(group, kind="stable")
    size = np.bincount(group)
    start = np.cumsum(size) - size
    comp = np.arange(size.size, dtype=np.int64)
    total = size[ga] * size[gb]
    done = np.zeros(ga.size, dtype=np.int64)
    pending = np.arange(ga.size)
    while pending.size:
        pending = pending[np.argsort(done[pending] > 0, kind="stable")]
        take = np.minimum(total[pending] - done[pending], np.where(done[pending], _PAIR_CHUNK, 1))
        take = np.clip(_PAIR_CHUNK - (np.cumsum(take) - take), 0, take)
        owner = np.repeat(np.arange(pending.size), take)
        k = np.arange(owner.size) - np.repeat(np.cumsum(take) - take, take) + done[pending][owner]
        c = pending[owner]
        a = members[start[ga[c]] + k // size[gb[c]]]
        b = members[start[gb[c]] + k % size[gb[c]]]
        hit = np.unique(c[_touching(lo, hi, a, b, tol)])
        if hit.size:
            comp = _merge(comp, comp[ga[hit]], comp[gb[hit]])
        done[pending] += take
        open_ = (done[pending] < total[pending]) & (comp[ga[pending]] != comp[gb[pending]])
        pending = pending[open_ & ((done[pending] == 0) | (total[pending] <= _SMALL_LINK))]
    large = np.flatnonzero((done < total) & (total > _SMALL_LINK))
    return _link_large(lo, hi, tol, comp, (members, start, size), ga[large], gb[large])


def _link_large(
    lo: FloatArray,
    hi: FloatArray,
    tol: float,
    comp: IntArray,
    layout: tuple[IntArray, IntArray, IntArray],
    ga: IntArray,
    gb: IntArray,
) -> IntArray:
    """``comp`` with the large candidate pairs ``(ga[i], gb[i])`` linked where they touch."""
    members, start, size = layout
    parent: dict[int, int] = {}

    def root(x: int) -> int:
        while x in parent:
            x = parent[x]
        return x

    for a, b in zip(ga.tolist(), gb.tolist(), strict=True):
        ra, rb = root(int(comp[a])), root(int(comp[b]))
        if ra != rb and _any_touch(
            lo,
            hi,
            members[start[a] : start[a] + size[a]],
            members[start[b] : start[b] + size[b]],
            tol,
        ):
            parent[ra] = rb
    if not parent:
        return comp
    keys = np.fromiter(parent, dtype=np.int64, count=len(parent))
    return _merge(comp, keys, np.array([root(int(k)) for k in keys], dtype=np.int64))


def _near(
    lo: FloatArray, hi: FloatArray, hull_lo: FloatArray, hull_hi: FloatArray, tol: float
) -> NDArray[np.bool_]:
    """Which boxes touch the box ``[hull_lo, hull_hi]``."""
    return np.asarray(np.all((hull_lo <= hi + tol) & (lo <= hull_hi + tol), axis=1))


def _any_touch(lo: FloatArray, hi: FloatArray, a: IntArray, b: IntArray, tol: float) -> bool:
    """Whether a box of ``a`` touches a box of ``b``: a dual-tree search.

    Each side keeps only its boxes that touch the other side's hull; sides too
    large to compare pairwise are halved at the median of their widest axis.
    """
    stack = [(a, b)]
    while stack:
        a, b = stack.pop()
        a = a[_near(lo[a], hi[a], lo[b].min(axis=0), hi[b].max(axis=0), tol)]
        if a.size:
            b = b[_near(lo[b], hi[b], lo[a].min(axis=0), hi[a].max(axis=0), tol)]
        if not (a.size and b.size):
            continue
        if a.size * b.size <= _PAIR_CHUNK:
            pairs = np.repeat(a, b.size), np.tile(b, a.size)
            if _touching(lo, hi, *pairs, tol).any():
                return True
            continue
        if a.size < b.size:
            a, b = b, a
        axis = int(np.argmax(hi[a].max(axis=0) - lo[a].min(axis=0)))
        order = a[np.argsort(lo[a, axis], kind="stable")]
        half = order.size // 2
        stack += [(order[:half], b), (order[half:], b)]
    return False


def connected_components(lo: FloatArray, hi: FloatArray, tol: float) -> IntArray:
    """Label boxes so that touching boxes (gap <= ``tol`` on every axis) share a label.

    Labels are ``0, 1, ...`` in order of each component's first box.
    """
    L = lo.shape[0]
    if L == 0:
        return np.zeros(0, dtype=np.int64)
    group = _groups(lo, hi, tol)
    if int(group.max()) + 1 == L:  # no two boxes share a group: the usual paving
        raw = _merge(np.arange(L, dtype=np.int64), *_touching_pairs(lo, hi, tol))
        return _first_seen_order(raw)
    order = np.argsort(group, kind="stable")
    bounds = np.flatnonzero(np.r_[True, group[order][1:] != group[order][:-1]])
    hull_lo = np.minimum.reduceat(lo[order], bounds, axis=0)
    hull_hi = np.maximum.reduceat(hi[order], bounds, axis=0)
    ga, gb = _candidate_pairs(hull_lo, hull_hi, tol)
    return _first_seen_order(_link(lo, hi, tol, group, ga, gb)[group])


def _first_seen_order(raw: IntArray) -> IntArray:
    """Component labels renumbered ``0, 1, ...`` in order of each component's first box."""
    _, first_index, inverse = np.unique(raw, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first_index))
    return np.asarray(rank[inverse.reshape(raw.size)], dtype=np.int64)
