"""Clusters of the leaves and their ranking.

Leaves are grouped into connected components
(:func:`~sosbox.engine.clusters.connected_components`, touching within
:func:`cluster_tol`), dead ends apart from the other leaves.  Clusters are
ranked by: has a resolved or inside leaf (first); size of its smallest leaf
(clusters without one only); fewest certified outliers; most leaves;
smallest hull; lowest corner.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import Box, box_sizes
from sosbox.engine.clusters import connected_components
from sosbox.engine.leaves import LeafKind, LeafSet

__all__ = ["SETTLED", "Cluster", "cluster_labels", "cluster_tol", "rank_clusters"]

#: The leaf kinds that make a cluster settled: it reached the resolution or was proven inside.
SETTLED = np.array([k for k in LeafKind if k.settles], dtype=np.int8)


@dataclass(frozen=True)
class Cluster:
    """A connected set of leaves.

    Attributes
    ----------
    lo, hi
        Hull of the cluster's leaves.
    support
        Number of leaves in the cluster.
    outliers
        Fewest certified-inconsistent measurements among its leaves.
    leaves
        Indices into the result's leaves.
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    support: int
    outliers: int
    leaves: tuple[int, ...]

    @property
    def box(self) -> Box:
        """The hull as a :class:`~sosbox.core.box.Box`."""
        return Box(self.lo, self.hi)

    def project(self, axes: Sequence[int]) -> Cluster:
        """The cluster with its hull restricted to ``axes`` (in that order)."""
        return replace(self, lo=tuple(self.lo[k] for k in axes), hi=tuple(self.hi[k] for k in axes))

    @property
    def size(self) -> float:
        """Product of the hull's widths."""
        return float(np.prod(np.subtract(self.hi, self.lo)))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "lo": list(self.lo),
            "hi": list(self.hi),
            "size": self.size,
            "support": self.support,
            "outliers": self.outliers,
        }


def cluster_tol(box: Box) -> float:
    """Leaves touch when within ``1e-9 * max initial width`` of each other on every axis."""
    return 1e-9 * float(np.max(np.subtract(box.hi, box.lo)))


def cluster_labels(leaves: LeafSet, tol: float) -> NDArray[np.int64]:
    """Connected components, computed apart for dead ends and for the other leaves.

    A dead end holds no point with at most ``b`` violated measurements (all
    its children were pruned), so it must not widen the hull of a cluster of
    leaves that may hold such points.
    """
    labels = np.zeros(len(leaves), dtype=np.int64)
    offset = 0
    dead = leaves.kind == LeafKind.DEAD_END
    for group in (~dead, dead):
        members = np.flatnonzero(group)
        if members.size:
            labels[members] = (
                connected_components(leaves.lo[members], leaves.hi[members], tol) + offset
            )
            offset = int(labels[members].max()) + 1
    return labels


def rank_clusters(leaves: LeafSet, labels: NDArray[np.int64]) -> list[Cluster]:
    """The clusters of ``leaves`` (one per label), best first.

    Outlier counts are compared between boxes of one resolution only: a large
    dead end always has fewer certified outliers than a small box.  So
    clusters with a resolved or inside leaf come first, the others by their smallest
    leaf, and only then fewest outliers, most leaves, smallest hull, lowest
    corner.
    """
    sizes = box_sizes(leaves.lo, leaves.hi)
    ranked: list[tuple[tuple[Any, ...], Cluster]] = []
    for label in range(int(labels.max()) + 1 if len(labels) else 0):
        members = np.flatnonzero(labels == label)
        cluster = Cluster(
            lo=tuple(float(v) for v in leaves.lo[members].min(axis=0)),
            hi=tuple(float(v) for v in leaves.hi[members].max(axis=0)),
            support=int(members.size),
            outliers=int(leaves.outliers[members].min()),
            leaves=tuple(int(i) for i in members),
        )
        resolved = bool(np.any(np.isin(leaves.kind[members], SETTLED)))
        resolution = 0.0 if resolved else float(sizes[members].min())
        key = (
            not resolved,
            resolution,
            cluster.outliers,
            -cluster.support,
            cluster.size,
            cluster.lo,
        )
        ranked.append((key, cluster))
    ranked.sort(key=lambda item: item[0])
    return [cluster for _, cluster in ranked]
