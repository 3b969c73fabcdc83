"""Tightening: more levels for small clusters of resolved leaves with a loose hull.

A point on a corner shared by up to ``2^n`` min-size leaves keeps them all
(and maybe a few neighbours the test cannot refute), so their hull can reach
several times a leaf.  After a search that ran to the end, each cluster of at
most ``4^n`` resolved leaves whose hull exceeds ``2 * min_size`` goes through
one more level of the search (:func:`~sosbox.engine.levels.next_level`, with
the fallback split), its surviving children replacing it and leaves none of
whose children survive becoming dead ends; up to :data:`ROUNDS` rounds, until
no such cluster is left.  Children cover their parents, so the paving keeps
its guarantee.  Larger clusters (a ring, a noisy region) are left alone.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox.engine.backend_call import StopSearch
from sosbox.engine.clusters import connected_components
from sosbox.engine.context import SearchContext
from sosbox.engine.leaves import LeafKind, LeafSet
from sosbox.engine.levels import leaves_of, next_level
from sosbox.splitting.strategies import SplitStrategy

__all__ = ["LEAVES_PER_AXIS", "ROUNDS", "tighten"]

#: Most tightening rounds.
ROUNDS = 6
#: Clusters of at most this many leaves per axis (``4^n`` leaves) are tightened.
LEAVES_PER_AXIS = 4


def tighten(
    ctx: SearchContext,
    leaves: LeafSet,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    tol: float,
) -> LeafSet:
    """Tighten the loose small clusters of ``leaves``; return the leaves grouped by kind.

    ``tol`` is the clusters' touching tolerance.  The pass stays within
    ``max_boxes`` (a round that might exceed it is not started) and a guard
    firing during a round drops that round only: the leaves before it are a
    complete answer already.
    """
    n = leaves.lo.shape[1]
    try:
        for _ in range(ROUNDS):
            parents = _loose_leaves(leaves, ctx.settings.min_size, tol)
            if parents.size == 0:
                break
            # The evaluated parents, their children and fallback children, at most.
            per_parent = 1 + sum(
                s.split(leaves.lo[:1], leaves.hi[:1])[0].shape[1]
                for s in (split, fallback)
                if s is not None
            )
            if ctx.stats.boxes_evaluated + parents.size * per_parent > ctx.settings.max_boxes:
                break
            ctx.stats.tightened += parents.size
            # Leaves keep no measurement states: the parents are evaluated afresh.
            state = np.zeros((parents.size, ctx.N), dtype=np.int8)
            frontier = ctx.evaluate(leaves.lo[parents], leaves.hi[parents], state)
            children, dead_ends = next_level(ctx, frontier, split, fallback)
            keep = np.ones(len(leaves), dtype=bool)
            keep[parents] = False
            leaves = LeafSet.concatenate(
                [leaves.select(keep), leaves_of(children, LeafKind.RESOLVED), dead_ends], n
            )
    except StopSearch:
        pass
    return leaves.by_kind()


def _loose_leaves(leaves: LeafSet, min_size: float, tol: float) -> NDArray[np.int64]:
    """Resolved leaves in clusters of at most ``4^n`` leaves with a hull over ``2 * min_size``."""
    n = leaves.lo.shape[1]
    resolved = np.flatnonzero(leaves.kind == LeafKind.RESOLVED)
    if resolved.size == 0:
        return resolved
    labels = connected_components(leaves.lo[resolved], leaves.hi[resolved], tol)
    targets = [np.zeros(0, dtype=np.int64)]
    for label in range(int(labels.max()) + 1):
        members = resolved[labels == label]
        hull = np.prod(leaves.hi[members].max(axis=0) - leaves.lo[members].min(axis=0))
        if members.size <= LEAVES_PER_AXIS**n and hull > 2 * min_size:
            targets.append(members)
    return np.concatenate(targets)
