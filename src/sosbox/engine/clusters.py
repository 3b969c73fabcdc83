"""Connected components of a paving (boxes that touch or overlap)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components as graph_components

from sosbox.core.box import FloatArray

__all__ = ["connected_components"]

_PAIR_BLOCK = 2_000_000


def _touching_pairs(lo: FloatArray, hi: FloatArray, tol: float) -> tuple[NDArray[np.int64], ...]:
    """Index pairs ``(a, b)`` of boxes whose gap is <= ``tol`` on every axis.

    A sweep along axis 0: after sorting by ``lo[:, 0]``, box ``a`` can only touch
    the boxes ``b > a`` with ``lo_b[0] <= hi_a[0] + tol``.
    """
    order = np.argsort(lo[:, 0], kind="stable")
    slo, shi = lo[order], hi[order]
    starts = np.arange(len(lo)) + 1
    ends = np.searchsorted(slo[:, 0], shi[:, 0] + tol, side="right")
    counts = np.maximum(ends - starts, 0)
    firsts, seconds = [], []
    a0 = 0
    while a0 < len(lo):
        # Take as many sweep rows as fit in one block of candidate pairs.
        cum = np.cumsum(counts[a0:])
        a1 = a0 + max(1, int(np.searchsorted(cum, _PAIR_BLOCK, side="right")))
        block = counts[a0:a1]
        a = np.repeat(np.arange(a0, a1), block)
        b = starts[a] + np.arange(a.size) - np.repeat(np.cumsum(block) - block, block)
        touch = np.all((slo[b] <= shi[a] + tol) & (slo[a] <= shi[b] + tol), axis=1)
        firsts.append(order[a[touch]])
        seconds.append(order[b[touch]])
        a0 = a1
    return np.concatenate(firsts), np.concatenate(seconds)


def connected_components(lo: FloatArray, hi: FloatArray, tol: float) -> NDArray[np.int64]:
    """Label boxes so that touching boxes (gap <= ``tol`` on every axis) share a label.

    Labels are ``0, 1, ...`` in order of each component's first box.
    """
    L = lo.shape[0]
    if L == 0:
        return np.zeros(0, dtype=np.int64)
    a, b = _touching_pairs(lo, hi, tol)
    graph = coo_matrix((np.ones(a.size, dtype=np.int8), (a, b)), shape=(L, L))
    _, raw = graph_components(graph, directed=False)
    _, first_index, inverse = np.unique(raw, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first_index))
    return np.asarray(rank[inverse], dtype=np.int64)
