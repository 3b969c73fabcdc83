"""The level loop: evaluate, keep survivors, stop at ``min_size``, split, fall back.

Per level, surviving boxes of size ``<= min_size`` become ``RESOLVED`` leaves
and the others are split by the primary strategy (:func:`next_level`).  A box
none of whose children survive is divided again by the fallback strategy; if
none of those children survive either, it becomes a ``DEAD_END`` leaf.  Its
children cover it, so it holds no point with at most ``b`` violated
measurements; it is kept as the smallest box along its branch that the test
could not reject.  A guard (:class:`~sosbox.engine.backend_call.StopSearch`)
turns the frontier of the level being processed into ``UNFINISHED`` leaves.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sosbox.core.box import Box, FloatArray, box_sizes
from sosbox.engine.backend_call import StopSearch
from sosbox.engine.context import SearchContext
from sosbox.engine.frontier import BoolArray, Frontier
from sosbox.engine.leaves import LeafKind, LeafSet
from sosbox.splitting.strategies import SplitStrategy

__all__ = ["LevelOutcome", "ProgressCallback", "leaves_of", "next_level", "run_levels"]

#: ``callback(level, frontier_size)``, called once per level.
ProgressCallback = Callable[[int, int], None]


@dataclass(frozen=True)
class LevelOutcome:
    """The leaves of the level loop, the boxes it explored and why it stopped."""

    leaves: LeafSet
    explored: list[tuple[FloatArray, FloatArray]]
    stop_reason: str


def leaves_of(frontier: Frontier, kind: LeafKind) -> LeafSet:
    """The boxes of ``frontier`` as leaves of one ``kind``."""
    return LeafSet.of(kind, frontier.lo, frontier.hi, frontier.counts)


def run_levels(
    ctx: SearchContext,
    box: Box,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    progress: ProgressCallback | None,
) -> LevelOutcome:
    """Levels from the root until the frontier is empty or a guard stops the search."""
    settings = ctx.settings
    leaves: list[LeafSet] = []
    explored: list[tuple[FloatArray, FloatArray]] = []
    stop_reason = "exhausted"
    frontier = Frontier.root(box, ctx.N)
    try:
        root = ctx.evaluate(frontier.lo, frontier.hi, frontier.state.copy())
        frontier = root.take(ctx.survives(root.counts))
        while len(frontier):
            ctx.stats.levels += 1
            if progress is not None:
                progress(ctx.stats.levels, len(frontier))
            if settings.record_explored:
                explored.append((frontier.lo.copy(), frontier.hi.copy()))
            small = box_sizes(frontier.lo, frontier.hi) <= settings.min_size
            if small.any():
                leaves.append(leaves_of(frontier.take(small), LeafKind.RESOLVED))
                frontier = frontier.take(~small)
            if not len(frontier):
                break
            frontier, dead_ends = next_level(ctx, frontier, split, fallback)
            leaves.append(dead_ends)
    except StopSearch as stop:
        stop_reason = stop.reason
        leaves.append(leaves_of(frontier, LeafKind.UNFINISHED))
    return LevelOutcome(LeafSet.concatenate(leaves, ctx.family.dim), explored, stop_reason)


def next_level(
    ctx: SearchContext,
    frontier: Frontier,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
) -> tuple[Frontier, LeafSet]:
    """Split every box of ``frontier``; return the surviving children and the dead ends."""
    c_lo, c_hi, c_state, C = frontier.split(split)
    ctx.reserve(c_lo.shape[0])
    children = ctx.evaluate(c_lo, c_hi, c_state)
    alive = ctx.survives(children.counts)
    dead = np.asarray(~alive.reshape(len(frontier), C).any(axis=1), dtype=bool)
    survivors = [children.take(alive)]
    if fallback is not None and dead.any():
        rescuers, rescued = _fallback(ctx, frontier, children, C, dead, fallback)
        survivors.append(rescuers)
        dead[np.flatnonzero(dead)[rescued]] = False
    return Frontier.concatenate(survivors), leaves_of(frontier.take(dead), LeafKind.DEAD_END)


def _fallback(
    ctx: SearchContext,
    frontier: Frontier,
    children: Frontier,
    C: int,
    dead: BoolArray,
    fallback: SplitStrategy,
) -> tuple[Frontier, BoolArray]:
    """Divide the dead-end boxes again; return surviving children and which parents they rescue.

    A fallback child starts with its parent's states, and takes all the
    states of a primary child ``c`` that contains it (a superset of the
    parent's: ``c`` inherited those and settled more).
    """
    parents = frontier.take(dead)
    Md, N, n = len(parents), ctx.N, parents.lo.shape[1]
    f_lo, f_hi = fallback.split(parents.lo, parents.hi)
    C2 = f_lo.shape[1]
    ctx.reserve(Md * C2)
    ctx.stats.fallback_splits += Md
    state = np.repeat(parents.state[:, None, :], C2, axis=1)
    idx = np.flatnonzero(dead)
    p_lo = children.lo.reshape(-1, C, n)[idx]
    p_hi = children.hi.reshape(-1, C, n)[idx]
    p_state = children.state.reshape(-1, C, N)[idx]
    for c in range(C):
        within = np.all((p_lo[:, None, c] <= f_lo) & (f_hi <= p_hi[:, None, c]), axis=2)
        state = np.where(within[:, :, None], p_state[:, None, c, :], state)
    result = ctx.evaluate(
        f_lo.reshape(Md * C2, n), f_hi.reshape(Md * C2, n), state.reshape(Md * C2, N)
    )
    alive = ctx.survives(result.counts)
    rescued = np.asarray(alive.reshape(Md, C2).any(axis=1), dtype=bool)
    return result.take(alive), rescued
