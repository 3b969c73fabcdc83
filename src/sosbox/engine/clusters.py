"""Connected components of a paving (boxes that touch or overlap)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray

__all__ = ["connected_components"]


def connected_components(lo: FloatArray, hi: FloatArray, tol: float) -> NDArray[np.int64]:
    """Label boxes so that touching boxes (gap <= ``tol`` on every axis) share a label.

    Labels are ``0, 1, ...`` in order of each component's first box.  A sweep
    along axis 0 keeps the work near-linear for pavings of thin clusters.
    """
    L = lo.shape[0]
    parent = np.arange(L)

    def find(i: int) -> int:
        root = i
        while parent[root] != root:
            root = int(parent[root])
        while parent[i] != root:
            parent[i], i = root, int(parent[i])
        return root

    order = np.argsort(lo[:, 0], kind="stable")
    slo, shi = lo[order], hi[order]
    ends = np.searchsorted(slo[:, 0], shi[:, 0] + tol, side="right")
    for a in range(L):
        b = np.arange(a + 1, ends[a])
        if b.size == 0:
            continue
        touch = np.all((slo[b] <= shi[a] + tol) & (slo[a] <= shi[b] + tol), axis=1)
        ra = find(int(order[a]))
        for j in order[b[touch]]:
            rb = find(int(j))
            if rb != ra:
                parent[rb] = ra
    roots = np.array([find(i) for i in range(L)], dtype=np.int64)
    _, labels = np.unique(roots, return_inverse=True)
    first: dict[int, int] = {}
    for lab in labels:
        first.setdefault(int(lab), len(first))
    return np.array([first[int(lab)] for lab in labels], dtype=np.int64)
