"""Tightening: more levels for small clusters of resolved leaves with a loose hull.

A point on a corner shared by up to ``2^n`` resolved leaves keeps them all
(and maybe a few neighbours the test cannot refute), so their hull can reach
several times a leaf.  After a search that ran to the end, each cluster of at
most ``4^n`` resolved leaves whose hull is *loose* (its size over the size
axes exceeds ``2 * min_size``, or its width on an axis with a ``min_width``
exceeds twice that width: :meth:`~sosbox.engine.resolution.Resolution.loose`)
goes through one more level of the search
(:func:`~sosbox.engine.levels.next_level`, with the fallback split), cut on
its loose axes only; its surviving children replace it and leaves none of
whose children survive become dead ends; up to :data:`ROUNDS` rounds, until
no such cluster is left.  Children cover their parents, so the paving keeps
its guarantee.  Larger clusters (a ring, a noisy region) are left alone.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox.engine.backend_call import StopSearch
from sosbox.engine.clusters import connected_components
from sosbox.engine.context import SearchContext
from sosbox.engine.frontier import OpenSets
from sosbox.engine.leaves import LeafKind, LeafSet
from sosbox.engine.levels import leaves_of, next_level
from sosbox.engine.resolution import Resolution
from sosbox.splitting.strategies import SplitStrategy

__all__ = ["LEAVES_PER_AXIS", "LOOSE_FACTOR", "ROUNDS", "tighten"]

#: Most tightening rounds.
ROUNDS = 6
#: Clusters of at most this many leaves per axis (``4^n`` leaves) are tightened.
LEAVES_PER_AXIS = 4
#: A hull is loose when it exceeds this many times the resolution.
LOOSE_FACTOR = 2.0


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
            parents, axes = _loose_leaves(leaves, ctx.resolution, tol)
            if parents.size == 0:
                break
            # The evaluated parents, their children and fallback children, at most.
            per_parent = 1 + sum(
                s.split(leaves.lo[:1], leaves.hi[:1])[0].shape[1]
                for s in (split, fallback)
                if s is not None
            )
            if ctx.stats.boxes_evaluated + parents.size * per_parent > ctx.max_boxes:
                break
            ctx.stats.tightened += parents.size
            # Leaves keep no measurement states: the parents are evaluated afresh.
            fresh = OpenSets.all_open(parents.size, ctx.N)
            frontier = ctx.evaluate(leaves.lo[parents], leaves.hi[parents], fresh)
            children, ended = next_level(ctx, frontier, split, fallback, axes)
            keep = np.ones(len(leaves), dtype=bool)
            keep[parents] = False
            leaves = LeafSet.concatenate(
                [leaves.select(keep), leaves_of(children, LeafKind.RESOLVED), ended], n
            )
    except StopSearch:
        pass
    return leaves.by_kind()


def _loose_leaves(
    leaves: LeafSet, resolution: Resolution, tol: float
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Resolved leaves in clusters of at most ``4^n`` leaves with a loose hull, and their axes.

    Clusters holding an inside leaf are left alone.

    Returns the leaf indices and, per leaf, the ``(n,)`` loose axes of its
    cluster's hull (the axes it is cut on).
    """
    n = leaves.lo.shape[1]
    settled = np.flatnonzero(np.isin(leaves.kind, [LeafKind.RESOLVED, LeafKind.INSIDE]))
    targets = [np.zeros(0, dtype=np.int64)]
    axes = [np.zeros((0, n), dtype=bool)]
    if settled.size == 0:
        return targets[0], axes[0]
    labels = connected_components(leaves.lo[settled], leaves.hi[settled], tol)
    for label in range(int(labels.max()) + 1):
        members = settled[labels == label]
        # An inside leaf stands for the many resolved leaves it would have been split into.
        if members.size > LEAVES_PER_AXIS**n or np.any(leaves.kind[members] == LeafKind.INSIDE):
            continue
        loose = resolution.loose(
            leaves.lo[members].min(axis=0), leaves.hi[members].max(axis=0), LOOSE_FACTOR
        )
        if loose.any():
            targets.append(members)
            axes.append(np.repeat(loose[None, :], members.size, axis=0))
    return np.concatenate(targets), np.concatenate(axes)
