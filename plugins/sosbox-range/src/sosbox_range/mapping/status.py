"""The status rules: what a finished search says about its beacon."""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum

import numpy as np

from sosbox.plugin_api import Cluster, LeafKind, SearchResult

__all__ = ["BeaconStatus", "hull_fill", "status_of"]


class BeaconStatus(StrEnum):
    """A beacon's status; each is the string written to the outputs."""

    OK = "ok"
    EMPTY = "empty"
    DEAD_END = "dead_end"
    UNFINISHED = "unfinished"
    AMBIGUOUS = "ambiguous"
    FAILED = "failed"
    ERROR = "error"


#: A best cluster whose leaves fill less of its hull than this is an arc or a ring.
_RING_FILL = 0.25


#: Cells per axis of the grid on which :func:`hull_fill` projects leaves onto the position.
_FILL_GRID = 64


def hull_fill(result: SearchResult, cluster: Cluster, dim: int) -> float:
    """The fraction of the cluster's position hull that its leaves cover.

    Without extra unknowns it is the leaves' total size over the hull's.  With
    them (a scale ``s``) the consistent set is a thin ridge along which position
    and ``s`` trade off, filling little of its hull although its position
    projection is solid; so the leaves are projected onto the position axes
    and the covered share of a grid (leaf resolution, at most
    :data:`_FILL_GRID` cells per axis; a cell counts when its centre is
    covered) is measured instead.
    """
    leaves = list(cluster.leaves)
    if result.leaves_lo.shape[1] == dim:
        size = cluster.size
        return float(np.sum(result.leaf_sizes[leaves])) / size if size else 1.0
    lo, hi = result.leaves_lo[leaves, :dim], result.leaves_hi[leaves, :dim]
    origin, width = lo.min(axis=0), hi.max(axis=0) - lo.min(axis=0)
    if np.any(width <= 0.0):
        return 1.0
    cells = np.clip(np.ceil(width / (hi - lo).min(axis=0)), 1, _FILL_GRID).astype(int)
    step = width / cells
    first = np.ceil((lo - origin) / step - 0.5).astype(int)
    last = np.floor((hi - origin) / step - 0.5).astype(int) + 1
    grid = np.zeros(tuple(cells), dtype=bool)
    for a, b in zip(first, last, strict=True):
        grid[tuple(slice(i, j) for i, j in zip(a, b, strict=True))] = True
    return float(grid.mean())


def status_of(
    result: SearchResult, clusters: Sequence[Cluster], budget: int, n: int, dim: int
) -> tuple[BeaconStatus, str]:
    """The beacon's status and, unless ``ok``, a message saying why.

    ``clusters`` are the search's (position) clusters, best first; ``budget``
    the outliers tolerated of the ``n`` ranges.
    """
    best = clusters[0] if clusters else None
    if result.stop_reason != "exhausted":
        return BeaconStatus.UNFINISHED, f"stopped by the {result.stop_reason} guard before min_size"
    if best is None:
        return BeaconStatus.EMPTY, (
            f"no box is consistent with {n - budget} of the {n} ranges: more outliers "
            "than tolerated or too small an error bound"
        )
    settled = [LeafKind.RESOLVED, LeafKind.INSIDE]
    n_resolved = sum(
        bool(np.any(np.isin(result.leaf_kinds[list(c.leaves)], settled))) for c in clusters
    )
    if n_resolved == 0:
        return (
            BeaconStatus.DEAD_END,
            "no sub-box of the best box survived: the box is above min_size",
        )
    if n_resolved > 1:
        return (
            BeaconStatus.AMBIGUOUS,
            f"{n_resolved} separate clusters reached min_size (e.g. a mirror image)",
        )
    filled = hull_fill(result, best, dim)
    if filled < _RING_FILL:
        return BeaconStatus.AMBIGUOUS, (
            f"the best box is mostly empty (its leaves fill {filled:.0%} of it): the consistent "
            "set is an arc or a ring, the geometry does not pin the beacon down"
        )
    return BeaconStatus.OK, ""
