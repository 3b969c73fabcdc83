"""Breadth-first branch and prune over boxes: the engine's entry point.

A box survives while at most ``b = floor(outlier_fraction * N)`` measurements
are *certified* inconsistent with it.  Survivors above their resolution
(``min_size``, and ``min_width`` per axis) are split; a survivor none of whose
children survive (after the fallback split too) is kept as a ``dead_end``
leaf, the smallest consistent box along its branch.  The parts:

* :mod:`~sosbox.engine.frontier`: boxes with per-(box, measurement) states,
  inherited by children;
* :mod:`~sosbox.engine.pair_test`: the per-pair test (sample signs, one
  backend call per batch, verified certificates, inside proofs);
* :mod:`~sosbox.engine.backend_call`: the untrusted backend behind checks,
  a failure policy and the deadline;
* :mod:`~sosbox.engine.context`: one search's shared state and box
  evaluation in chunks with early exit;
* :mod:`~sosbox.engine.resolution`: when a box is resolved, which axes
  may still be split;
* :mod:`~sosbox.engine.levels`: the level loop, split and fallback;
* :mod:`~sosbox.engine.tighten`: more levels for small loose clusters;
* :mod:`~sosbox.engine.ranking`: clusters of the leaves and their ranking,
  assembled here into the :class:`~sosbox.engine.result.SearchResult`;
* :mod:`~sosbox.engine.subtree`: the same search split into subtrees
  searched apart, and merged.
"""

from __future__ import annotations

import time

import numpy as np

from sosbox.backends.base import Backend, run_description
from sosbox.core.box import Box, FloatArray
from sosbox.core.settings import Settings
from sosbox.core.template import FamilyTemplate
from sosbox.engine.context import SearchContext
from sosbox.engine.leaves import LeafSet
from sosbox.engine.levels import run_levels
from sosbox.engine.progress import ProgressCallback
from sosbox.engine.ranking import cluster_labels, cluster_tol, rank_clusters
from sosbox.engine.resolution import check_resolution
from sosbox.engine.result import SearchResult, StopReason, merged_explored
from sosbox.engine.tighten import tighten
from sosbox.errors import ConfigError
from sosbox.splitting.strategies import SplitStrategy

__all__ = ["ProgressCallback", "branch_and_prune", "build_result", "checked_context"]


def branch_and_prune(
    family: FamilyTemplate,
    parameters: FloatArray,
    box: Box,
    backend: Backend,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    settings: Settings,
    progress: ProgressCallback | None = None,
) -> SearchResult:
    """Search ``box`` for the points consistent with all but a tolerated number of measurements.

    Parameters
    ----------
    family
        Numeric template of the constraint family.
    parameters
        ``(N, p)`` measurement parameters.
    box
        Initial box; its dimension must match the family's unknowns.
    backend
        Decides positivity problems; its certificates are verified here.
    split, fallback
        Primary split strategy and the optional fallback for dead ends.
    settings
        Budget, resolution (``min_size``, ``min_width``), verification mode
        and guards.
    progress
        Optional ``callback(report)`` called after each level with a
        :class:`~sosbox.engine.progress.LevelReport` (level, boxes alive,
        leaves by kind, tests, solves, elapsed).
    """
    started = time.perf_counter()
    theta = family.check_parameters(parameters)
    ctx = checked_context(family, theta, box, backend, settings)
    try:
        result = _run(ctx, box, split, fallback, progress)
    finally:
        ctx.close()
    result.elapsed = time.perf_counter() - started
    result.backend_info = run_description(backend)
    return result


def checked_context(
    family: FamilyTemplate,
    theta: FloatArray,
    box: Box,
    backend: Backend,
    settings: Settings,
) -> SearchContext:
    """The context of a search of ``box`` with checked parameters ``theta``.

    Raises :class:`~sosbox.errors.ConfigError` when the box's dimension is
    not the family's, the data are too large for the box, or the resolution
    is finer than the box's floating-point resolution.
    """
    if box.dim != family.dim:
        raise ConfigError(
            f"initial box has {box.dim} axes, family {family.name!r} has {family.dim} unknowns"
        )
    family.check_scale(theta, np.asarray(box.lo), np.asarray(box.hi))
    check_resolution(
        settings, np.asarray(box.lo), np.asarray(box.hi), family.name, family.variables
    )
    return SearchContext(family, theta, backend, settings)


def _run(
    ctx: SearchContext,
    box: Box,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    progress: ProgressCallback | None,
) -> SearchResult:
    """Levels, then tightening if the search ran to the end, then the ranked result."""
    outcome = run_levels(ctx, box, split, fallback, progress)
    leaves = outcome.leaves
    if outcome.stop_reason == StopReason.EXHAUSTED and len(leaves):
        leaves = tighten(ctx, leaves, split, fallback, cluster_tol(box))
    ctx.stats.solver_errors = ctx.call.solver_errors()
    return build_result(ctx, box, leaves, outcome.explored, outcome.stop_reason)


def build_result(
    ctx: SearchContext,
    box: Box,
    leaves: LeafSet,
    explored: list[tuple[FloatArray, FloatArray]],
    stop_reason: str,
    clusters: bool = True,
) -> SearchResult:
    """The :class:`SearchResult`: leaves and explored boxes in canonical order, ranked clusters.

    The order (:func:`~sosbox.engine.leaves.corner_order`) does not depend on
    the order the boxes were found in, so a search split into subtrees
    merges into the same result.  ``clusters=False`` leaves the clusters
    empty (a subtree's result: clusters belong to the whole paving).
    ``elapsed`` and ``backend_info`` are left for the caller to fill in.
    """
    leaves = leaves.sorted_by_corner()
    ranked = rank_clusters(leaves, cluster_labels(leaves, cluster_tol(box))) if clusters else []
    return SearchResult(
        family=ctx.family.name,
        initial_box=box,
        n_measurements=ctx.N,
        outliers_tolerated=ctx.budget,
        leaves_lo=leaves.lo,
        leaves_hi=leaves.hi,
        leaf_outliers=leaves.outliers,
        leaf_kinds=leaves.kind,
        clusters=ranked,
        stop_reason=stop_reason,
        stats=ctx.stats,
        settings=ctx.settings.to_dict(),
        elapsed=0.0,
        explored=merged_explored([explored]),
    )
