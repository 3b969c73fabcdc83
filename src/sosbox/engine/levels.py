"""The level loop: evaluate, keep survivors, stop at the resolution, split, fall back.

Per level, surviving boxes with no axis above its resolution
(:mod:`~sosbox.engine.resolution`: by default, size ``<= min_size``) become
``RESOLVED`` leaves; with ``inner_boxes``, boxes on which at least ``N - b``
measurements are proven to hold (``IN`` pairs) become ``INSIDE`` leaves, since
every sub-box would survive; the others are split by the primary strategy on their
splittable axes (:func:`next_level`).  A box the strategy cannot divide (a
child equal to it) is resolved too, so every strategy terminates.  A box none
of whose children survive is divided again by the fallback strategy; if none
of those children survive either, it becomes a ``DEAD_END`` leaf.  Its
children cover it, so it holds no point with at most ``b`` violated
measurements; it is kept as the smallest box along its branch that the test
could not reject.  A guard (:class:`~sosbox.engine.backend_call.StopSearch`)
turns the frontier of the level being processed into ``UNFINISHED`` leaves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import Box, FloatArray
from sosbox.engine.backend_call import StopSearch
from sosbox.engine.context import SearchContext
from sosbox.engine.frontier import BoolArray, Frontier, OpenSets
from sosbox.engine.leaves import LeafKind, LeafSet
from sosbox.engine.progress import LevelTally, ProgressCallback
from sosbox.engine.result import StopReason
from sosbox.splitting.strategies import SplitStrategy

__all__ = [
    "LevelOutcome",
    "leaves_of",
    "next_level",
    "run_levels",
    "split_boxes",
]


@dataclass(frozen=True)
class LevelOutcome:
    """The leaves of the level loop, the boxes it explored and why it stopped.

    ``frontier`` holds the open boxes when the loop paused (``pause``) with
    work left, else ``None``.
    """

    leaves: LeafSet
    explored: list[tuple[FloatArray, FloatArray]]
    stop_reason: StopReason
    frontier: Frontier | None = None


def leaves_of(frontier: Frontier, kind: LeafKind) -> LeafSet:
    """The boxes of ``frontier`` as leaves of one ``kind``."""
    return LeafSet.of(kind, frontier.lo, frontier.hi, frontier.counts)


def run_levels(
    ctx: SearchContext,
    box: Box,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    progress: ProgressCallback | None,
    start: Frontier | None = None,
    pause: int | None = None,
) -> LevelOutcome:
    """Levels until the frontier is empty or a guard stops the search.

    The loop starts from the root ``box``, or from ``start``: evaluated
    boxes that survived, as a paused loop returned them (``box`` is then
    unused).  With ``pause``, it returns before a level whose frontier holds
    at least ``pause`` boxes, that frontier in :attr:`LevelOutcome.frontier`.

    ``progress`` receives a :class:`~sosbox.engine.progress.LevelReport` after
    each level (the one a guard stops included).
    """
    settings = ctx.settings
    tally = None if progress is None else LevelTally(progress, ctx.stats)
    leaves: list[LeafSet] = []
    explored: list[tuple[FloatArray, FloatArray]] = []
    stop_reason = StopReason.EXHAUSTED
    frontier = Frontier.root(box, ctx.N) if start is None else start
    try:
        if start is None:
            root = ctx.evaluate(frontier.lo, frontier.hi, frontier.open)
            frontier = root.take(ctx.survives(root.counts))
        while len(frontier):
            if pause is not None and len(frontier) >= pause:
                paused = LeafSet.concatenate(leaves, ctx.family.dim)
                return LevelOutcome(paused, explored, stop_reason, frontier)
            ctx.stats.levels += 1
            if settings.record_explored:
                explored.append((frontier.lo.copy(), frontier.hi.copy()))
            axes = ctx.resolution.splittable(frontier.lo, frontier.hi)
            small = np.asarray(~axes.any(axis=1), dtype=bool)
            if small.any():
                leaves.append(leaves_of(frontier.take(small), LeafKind.RESOLVED))
                frontier, axes = frontier.take(~small), axes[~small]
            if settings.inner_boxes and len(frontier):
                inside = ctx.proven_inside(frontier.open)
                if inside.any():
                    leaves.append(leaves_of(frontier.take(inside), LeafKind.INSIDE))
                    frontier, axes = frontier.take(~inside), axes[~inside]
            if len(frontier):
                frontier, ended = next_level(ctx, frontier, split, fallback, axes)
                leaves.append(ended)
            if tally is not None:
                tally.report(leaves, len(frontier))
    except StopSearch as stop:
        stop_reason = stop.reason
        leaves.append(leaves_of(frontier, LeafKind.UNFINISHED))
        if tally is not None and ctx.stats.levels:
            tally.report(leaves, 0)
    return LevelOutcome(LeafSet.concatenate(leaves, ctx.family.dim), explored, stop_reason)


def next_level(
    ctx: SearchContext,
    frontier: Frontier,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    axes: BoolArray,
) -> tuple[Frontier, LeafSet]:
    """Split every box of ``frontier`` on its ``axes``; return the surviving children and leaves.

    ``axes`` (``(M, n)`` bool, a true entry per row) are the axes each box may
    be cut on.  The leaves are the dead ends and, ``RESOLVED``, the boxes the
    strategy could not divide.
    """
    scale = ctx.resolution.scale
    c_lo, c_hi, parent = split_boxes(split, frontier.lo, frontier.hi, axes, scale)
    stuck = _undivided(frontier.lo, frontier.hi, c_lo, c_hi, parent)
    if stuck.any():
        kept = ~stuck[parent]
        c_lo, c_hi, parent = c_lo[kept], c_hi[kept], parent[kept]
    ctx.reserve(c_lo.shape[0])
    children = ctx.evaluate(c_lo, c_hi, frontier.open.take(parent))
    alive = ctx.survives(children.counts)
    dead = ~stuck
    dead[parent[alive]] = False
    survivors = [children.take(alive)]
    if fallback is not None and dead.any():
        rescuers, rescued = _fallback(ctx, frontier, children, parent, dead, fallback, axes)
        survivors.append(rescuers)
        dead[np.flatnonzero(dead)[rescued]] = False
    ended = [leaves_of(frontier.take(dead), LeafKind.DEAD_END)]
    if stuck.any():
        ended.append(leaves_of(frontier.take(stuck), LeafKind.RESOLVED))
    return Frontier.concatenate(survivors), LeafSet.concatenate(ended, frontier.lo.shape[1])


def split_boxes(
    strategy: SplitStrategy,
    lo: FloatArray,
    hi: FloatArray,
    axes: BoolArray,
    scale: FloatArray,
) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Children of the boxes ``[lo, hi]``, cut on their ``axes`` where the strategy can.

    Returns ``(c_lo, c_hi, parent)``: children as rows, grouped by parent in
    order, ``parent[i]`` the row of child ``i``'s box.  A strategy with
    ``split_axes`` is called once per distinct row of ``axes``; one without
    it is called as ``split(lo, hi)``.
    """
    M, n = lo.shape
    if strategy.split_axes is None:
        c_lo, c_hi = strategy.split(lo, hi)
        C = c_lo.shape[1]
        return c_lo.reshape(M * C, n), c_hi.reshape(M * C, n), np.repeat(np.arange(M), C)
    patterns, group = np.unique(axes, axis=0, return_inverse=True)
    group = group.reshape(-1)
    parts_lo, parts_hi, parents = [], [], []
    for g, pattern in enumerate(patterns):
        rows = np.flatnonzero(group == g)
        g_lo, g_hi = strategy.split_axes(lo[rows], hi[rows], pattern, scale)
        C = g_lo.shape[1]
        parts_lo.append(g_lo.reshape(-1, n))
        parts_hi.append(g_hi.reshape(-1, n))
        parents.append(np.repeat(rows, C))
    parent = np.concatenate(parents)
    order = np.argsort(parent, kind="stable")
    return np.concatenate(parts_lo)[order], np.concatenate(parts_hi)[order], parent[order]


def _undivided(
    lo: FloatArray, hi: FloatArray, c_lo: FloatArray, c_hi: FloatArray, parent: NDArray[np.int64]
) -> BoolArray:
    """``(M,)``: the boxes a child of which equals the box (the split made no progress)."""
    same = np.all((c_lo == lo[parent]) & (c_hi == hi[parent]), axis=1)
    stuck = np.zeros(lo.shape[0], dtype=bool)
    stuck[parent[same]] = True
    return stuck


def _fallback(
    ctx: SearchContext,
    frontier: Frontier,
    children: Frontier,
    parent: NDArray[np.int64],
    dead: BoolArray,
    fallback: SplitStrategy,
    axes: BoolArray,
) -> tuple[Frontier, BoolArray]:
    """Divide the dead-end boxes again; return surviving children and which parents they rescue.

    A fallback child starts with its parent's states, and takes all the
    states of a primary child ``c`` that contains it (a superset of the
    parent's: ``c`` inherited those and settled more).  A dead end the
    fallback cannot divide is not rescued (its primary children cover it).
    """
    idx = np.flatnonzero(dead)
    parents = frontier.take(idx)
    f_lo, f_hi, f_parent = split_boxes(
        fallback, parents.lo, parents.hi, axes[idx], ctx.resolution.scale
    )
    stuck = _undivided(parents.lo, parents.hi, f_lo, f_hi, f_parent)
    if stuck.any():
        kept = ~stuck[f_parent]
        f_lo, f_hi, f_parent = f_lo[kept], f_hi[kept], f_parent[kept]
    ctx.reserve(f_lo.shape[0])
    ctx.stats.fallback_splits += int(np.count_nonzero(~stuck))
    known = _inherited(children, parent, idx, f_lo, f_hi, f_parent, parents.open)
    result = ctx.evaluate(f_lo, f_hi, known)
    alive = ctx.survives(result.counts)
    rescued = np.zeros(idx.size, dtype=bool)
    rescued[f_parent[alive]] = True
    return result.take(alive), rescued


def _inherited(
    children: Frontier,
    parent: NDArray[np.int64],
    idx: NDArray[np.int64],
    f_lo: FloatArray,
    f_hi: FloatArray,
    f_parent: NDArray[np.int64],
    parent_known: OpenSets,
) -> OpenSets:
    """What fallback children know: their parent's, or all of a primary child containing them.

    ``children`` (grouped by ``parent``) are the primary children of the
    frontier, ``idx`` the frontier rows of the fallback's parents and
    ``f_parent`` each fallback child's index into ``idx``.  Later primary
    children win where several contain a fallback child.
    """
    count = np.bincount(parent, minlength=int(idx.max()) + 1)
    start = np.cumsum(count) - count
    first, many = start[idx][f_parent], count[idx][f_parent]
    # Rows of [parents; primary children]: the parent by default.
    source = f_parent.copy()
    for c in range(int(many.max()) if many.size else 0):
        has = c < many
        row = np.where(has, first + c, 0)
        within = has & np.all((children.lo[row] <= f_lo) & (f_hi <= children.hi[row]), axis=1)
        source[within] = len(parent_known) + row[within]
    return OpenSets.concatenate([parent_known, children.open]).take(source)
