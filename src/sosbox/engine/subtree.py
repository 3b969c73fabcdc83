"""One search split into subtrees: the first levels, pieces searched apart, one merge.

The level loop treats the boxes of a frontier independently: a box's
children, their states and the leaves below it depend on the box and what it
inherited, never on the other boxes.  So the serial search is cut after its
first levels (:func:`split_search`: once the frontier holds at least
``pieces * boxes_per_piece`` boxes), the open boxes, with their states, are
dealt out to ``pieces`` :class:`SubtreePiece` objects (round robin, so that
neighbouring boxes go to different pieces), and each piece runs the rest of
the loop on its own (:func:`search_piece`), in any process.  What is global
is done once, after the merge (:func:`finish`): the clusters, and the
tightening of small loose clusters, which looks at the whole paving.  The
merged result then equals the serial one: the same leaves (kinds and outlier
counts) in the canonical order, clusters, best box, and the same counters
(``levels`` is the depth, the others are sums); ``elapsed`` is the searching
time summed over the parts.

The guards are limits of the whole search:

* ``max_boxes``: what the first levels left, ``max_boxes - evaluated``, is
  shared among the pieces in proportion to their boxes (each piece's
  :attr:`SubtreePiece.max_boxes`), so the boxes evaluated in all never exceed
  ``max_boxes``; the tightening afterwards checks the merged total.
* ``time_budget``: a wall-clock deadline (``time.time()``) fixed when the
  split starts; each piece gets the time left when it starts (none left: its
  boxes stay unfinished), and so does the tightening.  Across machines it
  assumes synchronised clocks.

A guard that fires makes the merged result differ from the serial one (which
would have stopped elsewhere), but it stays sound: the boxes a piece did not
finish are ``UNFINISHED`` leaves, and ``stop_reason`` says which guard fired.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

import numpy as np

from sosbox.backends.base import Backend, run_description
from sosbox.core.box import Box, FloatArray
from sosbox.core.settings import Settings
from sosbox.core.template import FamilyTemplate
from sosbox.engine.frontier import Frontier
from sosbox.engine.leaves import LeafKind, LeafSet
from sosbox.engine.levels import leaves_of, run_levels
from sosbox.engine.progress import ProgressCallback
from sosbox.engine.ranking import cluster_tol
from sosbox.engine.result import SearchResult, SearchStats, StopReason, merged_backend_info
from sosbox.engine.search import build_result, checked_context
from sosbox.engine.tighten import tighten
from sosbox.errors import ConfigError
from sosbox.splitting.strategies import SplitStrategy

__all__ = [
    "BOXES_PER_PIECE",
    "SubtreePiece",
    "SubtreeSplit",
    "finish",
    "search_piece",
    "split_search",
]

#: Open boxes per piece at which the first levels stop, by default.
BOXES_PER_PIECE = 4


@dataclass(frozen=True)
class SubtreePiece:
    """Open boxes of a split search, to be searched to the end apart from the others.

    Picklable with the standard library (arrays and numbers only); its size
    is that of the boxes and their open measurements.

    Attributes
    ----------
    initial_box
        The initial box of the whole search.
    frontier
        The piece's open boxes: evaluated, surviving, with their states.
    level
        The levels the search ran before the split (the frontier's depth).
    max_boxes
        This piece's share of the ``max_boxes`` guard.
    deadline
        Wall-clock (``time.time()``) end of the ``time_budget``, or None.
    index, count
        The piece's number and the number of pieces of the split.
    """

    initial_box: Box
    frontier: Frontier
    level: int
    max_boxes: int
    deadline: float | None
    index: int
    count: int

    def __len__(self) -> int:
        return len(self.frontier)


@dataclass(frozen=True)
class SubtreeSplit:
    """The first levels of a search and the pieces left to search.

    ``prefix`` is a partial result: the leaves, counters and explored boxes
    of the first levels only (the pieces' boxes are in none of its leaves),
    to be merged with the pieces' results by :func:`finish`.  With no pieces
    (the search ended, or a guard fired, before the frontier grew large
    enough), :func:`finish` of the prefix alone is the serial result.
    ``deadline`` is the wall-clock end of the ``time_budget`` (None
    without one), for the pieces and the tightening.
    """

    prefix: SearchResult
    pieces: tuple[SubtreePiece, ...]
    deadline: float | None = None


def split_search(
    family: FamilyTemplate,
    parameters: FloatArray,
    box: Box,
    backend: Backend,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    settings: Settings,
    pieces: int,
    boxes_per_piece: int = BOXES_PER_PIECE,
    progress: ProgressCallback | None = None,
) -> SubtreeSplit:
    """Run the serial search until its frontier holds ``pieces * boxes_per_piece`` boxes; split it.

    Piece ``i`` gets the open boxes ``i, i + pieces, i + 2 pieces, ...`` of
    the frontier and a share of the remaining ``max_boxes`` in proportion to
    its boxes.  Arguments are those of
    :func:`~sosbox.engine.search.branch_and_prune`;
    :class:`~sosbox.errors.ConfigError` unless ``pieces`` and
    ``boxes_per_piece`` are integers >= 1.
    """
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (pieces, boxes_per_piece)):
        raise ConfigError(
            f"pieces and boxes_per_piece must be integers, got {pieces!r} and {boxes_per_piece!r}"
        )
    if pieces < 1 or boxes_per_piece < 1:
        raise ConfigError(
            f"pieces and boxes_per_piece must be >= 1, got {pieces} and {boxes_per_piece}"
        )
    started, wall = time.perf_counter(), time.time()
    theta = family.check_parameters(parameters)
    ctx = checked_context(family, theta, box, backend, settings)
    try:
        outcome = run_levels(ctx, box, split, fallback, progress, pause=pieces * boxes_per_piece)
        ctx.stats.solver_errors = ctx.call.solver_errors()
    finally:
        ctx.close()
    prefix = build_result(ctx, box, outcome.leaves, outcome.explored, outcome.stop_reason)
    prefix.elapsed = time.perf_counter() - started
    prefix.backend_info = run_description(backend)
    frontier = outcome.frontier
    deadline = None if settings.time_budget is None else wall + settings.time_budget
    if frontier is None:
        return SubtreeSplit(prefix, (), deadline)
    rows = [np.arange(i, len(frontier), pieces) for i in range(pieces)]
    shares = _shares(settings.max_boxes - ctx.stats.boxes_evaluated, [r.size for r in rows])
    level = ctx.stats.levels
    parts = tuple(
        SubtreePiece(box, frontier.take(r), level, share, deadline, i, pieces)
        for i, (r, share) in enumerate(zip(rows, shares, strict=True))
    )
    return SubtreeSplit(prefix, parts, deadline)


def search_piece(
    family: FamilyTemplate,
    parameters: FloatArray,
    piece: SubtreePiece,
    backend: Backend,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    settings: Settings,
    progress: ProgressCallback | None = None,
) -> SearchResult:
    """Search a piece's boxes to the end: a partial result for :func:`finish`.

    ``settings`` must be those of the split.  Neither tightening nor
    clusters (they belong to the whole paving): ``clusters`` is empty.  The
    counters count this piece's work, ``levels`` from the root;
    ``progress`` gets the level from the root too.
    """
    started = time.perf_counter()
    theta = family.check_parameters(parameters)
    expected = piece.frontier.open.n_measurements
    if theta.shape[0] != expected:
        raise ConfigError(
            f"the piece comes from a search of {expected} measurements, got {theta.shape[0]}"
        )
    box = piece.initial_box
    left = _time_left(piece.deadline)
    ctx = checked_context(family, theta, box, backend, _with_time(settings, left))
    ctx.max_boxes = piece.max_boxes
    ctx.stats.levels = piece.level
    try:
        if left is not None and left <= 0.0:
            leaves = leaves_of(piece.frontier, LeafKind.UNFINISHED)
            outcome_explored: list[tuple[FloatArray, FloatArray]] = []
            stop_reason = StopReason.TIME_BUDGET
        else:
            outcome = run_levels(ctx, box, split, fallback, progress, start=piece.frontier)
            leaves, outcome_explored = outcome.leaves, outcome.explored
            stop_reason = outcome.stop_reason
        ctx.stats.solver_errors = ctx.call.solver_errors()
    finally:
        ctx.close()
    n = box.dim
    # Explored lists are indexed by level from the root: the split's levels are not this piece's.
    empty = (np.zeros((0, n)), np.zeros((0, n)))
    explored = [empty] * piece.level + outcome_explored if settings.record_explored else []
    result = build_result(ctx, box, leaves, explored, stop_reason, clusters=False)
    result.settings = settings.to_dict()
    result.elapsed = time.perf_counter() - started
    result.backend_info = run_description(backend)
    return result


def finish(
    parts: Sequence[SearchResult],
    family: FamilyTemplate,
    parameters: FloatArray,
    backend: Backend,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    settings: Settings,
    deadline: float | None = None,
) -> SearchResult:
    """Merge the prefix and the pieces' results, then tighten once as the serial search does.

    ``parts`` are the :attr:`SubtreeSplit.prefix` and the result of every
    piece (:meth:`SearchResult.merge`); ``backend`` is used for the
    tightening only, and its counts are added.  ``deadline`` is the split's
    wall-clock deadline (:attr:`SubtreeSplit.deadline`), if any.  The
    tightening runs when every part ran to the end, within what is left of
    ``max_boxes`` and of the time; ``elapsed`` is the parts' plus its own.
    """
    started = time.perf_counter()
    merged = SearchResult.merge(parts, clusters=False)
    left = _time_left(deadline)
    if not merged.complete or merged.n_leaves == 0 or (left is not None and left <= 0.0):
        return SearchResult.merge([merged])  # the clusters, nothing to tighten
    theta = family.check_parameters(parameters)
    box = merged.initial_box
    ctx = checked_context(family, theta, box, backend, _with_time(settings, left))
    for counter in fields(SearchStats):  # the pair test shares the context's counters
        setattr(ctx.stats, counter.name, getattr(merged.stats, counter.name))
    try:
        leaves = LeafSet(
            merged.leaves_lo, merged.leaves_hi, merged.leaf_outliers, merged.leaf_kinds
        )
        leaves = tighten(ctx, leaves, split, fallback, cluster_tol(box))
        ctx.stats.solver_errors = merged.stats.solver_errors + ctx.call.solver_errors()
    finally:
        ctx.close()
    result = build_result(ctx, box, leaves, merged.explored, merged.stop_reason)
    result.settings = merged.settings
    result.elapsed = merged.elapsed + time.perf_counter() - started
    result.backend_info = merged_backend_info([merged.backend_info, run_description(backend)])
    return result


def _shares(total: int, sizes: list[int]) -> list[int]:
    """``total`` split in proportion to ``sizes`` (floors, the remainder to the first)."""
    weight = sum(sizes)
    shares = [total * s // weight for s in sizes]
    for i in range(total - sum(shares)):
        shares[i % len(shares)] += 1
    return shares


def _time_left(deadline: float | None) -> float | None:
    """Seconds to the wall-clock ``deadline`` (None: no deadline)."""
    return None if deadline is None else deadline - time.time()


def _with_time(settings: Settings, left: float | None) -> Settings:
    """``settings`` with ``time_budget = left`` when there is a deadline (and time left)."""
    if left is None or left <= 0.0:
        return settings
    return replace(settings, time_budget=left)
