"""The final tightening: each surviving cluster's hull searched again with a finer leaf.

After the final pass every point violating at most ``b`` ranges lies in a
surviving (not dead-end) leaf, hence in the hull of its cluster (position and
extra unknowns).  Searching each hull again with the same budget ``b`` and a
leaf :data:`FINER` times smaller (``min_size``; the extra unknowns' ``min_width``
:data:`FINER_EXTRA` times) finds
those points again: everything outside the hulls was excluded with the same
budget already, so the union of the new leaves (with the final pass's dead
ends) is a paving with the same guarantee, at a finer resolution.  The new
leaves replace the old ones in one :class:`~sosbox.plugin_api.SearchResult`
(:meth:`~sosbox.plugin_api.SearchResult.merge`), so clusters, leaves, stats
and plots stay coherent.  A tightening that cannot finish (no time left, a
guard fired) is dropped whole and the untightened result is kept, with the
reason reported.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from sosbox.plugin_api import LeafKind, SearchResult, Settings, search
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.deadline import Deadline
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.passes import position_clusters, search_pass
from sosbox_range.mapping.results import BeaconResult

if TYPE_CHECKING:
    from sosbox.plugin_api import Cluster, ProgressCallback

__all__ = [
    "CLUSTER_SECONDS_PER_LEAF",
    "FINER",
    "FINER_EXTRA",
    "MAX_TIGHTEN_BOXES",
    "finer_settings",
    "search_tightened",
]

#: The tightening's leaf is this many times smaller than the pass's (``min_size``, ``min_width``).
FINER = 10.0

#: The extra unknowns' (``s``) ``min_width`` is this many times smaller.  The box is a
#: projection on the position: on Plaza1 a 10x finer ``s`` took twice the boxes of a 3x
#: finer one for a box 0-6 % smaller.
FINER_EXTRA = 3.0

#: Boxes the tightening may evaluate in all (its leaves are clustered several times).
MAX_TIGHTEN_BOXES = 200_000

#: Seconds per leaf of the clustering after the tightening (measured: 30-50 us per pass
#: over the leaves, three passes): a tightening whose clustering would overrun the
#: deadline is dropped.
CLUSTER_SECONDS_PER_LEAF = 2e-4


def finer_settings(settings: Settings, dim: int) -> Settings:
    """``settings`` with ``min_size`` and the position's ``min_width`` divided by :data:`FINER`.

    The ``min_width`` of the extra unknowns (the axes from ``dim`` on) is
    divided by :data:`FINER_EXTRA`.
    """
    widths = settings.min_width
    finer = None
    if widths is not None:
        factors = [FINER if axis < dim else FINER_EXTRA for axis in range(len(widths))]
        finer = tuple(None if w is None else w / f for w, f in zip(widths, factors, strict=True))
    return replace(settings, min_size=settings.min_size / FINER, min_width=finer)


def search_tightened(
    beacon: BeaconData,
    options: MapOptions,
    settings: Settings,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None = None,
    run: Callable[..., SearchResult] = search,
    deadline: Deadline | None = None,
) -> BeaconResult:
    """:func:`search_pass` followed by the tightening of every surviving cluster's hull.

    ``deadline`` bounds the pass and the tightening (each hull's search gets
    the time left; none left: the tightening is skipped).  The result's
    ``tightening`` records ``done``, the untightened and tightened best box
    sizes (``before``, ``after``), the hulls searched and the finer
    resolution, or why it was skipped (``skipped``).
    """
    limit = deadline or Deadline(None)
    dim = beacon.dim
    record: dict[str, Any] = {}

    def tightened(
        family: Any, parameters: Any, box: Any, *, settings: Settings, progress: Any = None
    ) -> SearchResult:
        base = run(family, parameters, box, settings=settings, progress=progress)
        clusters = position_clusters(base, dim) if base.dim > dim else base.clusters
        record["before"] = clusters[0].project(range(dim)).size if clusters else None
        hulls = [c for c in clusters if base.cluster_kind(c) != LeafKind.DEAD_END.label]
        if not base.complete or not hulls:
            record["skipped"] = "the final pass did not finish" if hulls else "nothing to tighten"
            return base
        fine = finer_settings(settings, dim)
        parts = _hull_searches(run, (family, parameters), hulls, fine, limit, progress)
        if isinstance(parts, str):
            record["skipped"] = parts
            return base
        record["hulls"] = len(hulls)
        record["boxes"] = sum(p.stats.boxes_evaluated for p in parts)
        return _merged(base, parts)

    result = search_pass(beacon, options, settings, truth, progress, run=tightened)
    fine = finer_settings(settings, dim)
    info: dict[str, Any] = {
        "done": "skipped" not in record,
        "before": record.get("before"),
        "after": result.size,
        "min_size": fine.min_size,
        "min_width": None if fine.min_width is None else list(fine.min_width),
    }
    if "skipped" in record:
        info["after"] = info["before"]
        info["skipped"] = record["skipped"]
    else:
        info["hulls"], info["boxes"] = record["hulls"], record["boxes"]
    return replace(result, tightening=info)


def _hull_searches(
    run: Callable[..., SearchResult],
    problem: tuple[Any, Any],
    hulls: list[Cluster],
    fine: Settings,
    deadline: Deadline,
    progress: ProgressCallback | None,
) -> list[SearchResult] | str:
    """Every hull searched with ``fine`` settings, or why the tightening stops."""
    parts: list[SearchResult] = []
    boxes = 0
    for hull in hulls:
        if deadline.passed:
            return "no time left of the time budget"
        share = MAX_TIGHTEN_BOXES - boxes
        if share <= 0:
            return f"more than {MAX_TIGHTEN_BOXES} boxes"
        settings = replace(deadline.bound(fine), max_boxes=min(fine.max_boxes, share))
        box = (np.array(hull.lo), np.array(hull.hi))
        part = run(*problem, box, settings=settings, progress=progress)
        if not part.complete:
            return f"stopped by the {part.stop_reason} guard"
        boxes += part.stats.boxes_evaluated
        parts.append(part)
    left = deadline.left()
    if left is not None and sum(p.n_leaves for p in parts) * CLUSTER_SECONDS_PER_LEAF > left:
        return "no time left of the time budget to cluster the tightened leaves"
    return parts


def _merged(base: SearchResult, parts: list[SearchResult]) -> SearchResult:
    """``base``'s dead ends and every hull's leaves, as one result of ``base``'s search."""
    dead = base.leaf_kinds == LeafKind.DEAD_END
    kept = replace(
        base,
        leaves_lo=base.leaves_lo[dead],
        leaves_hi=base.leaves_hi[dead],
        leaf_outliers=base.leaf_outliers[dead],
        leaf_kinds=base.leaf_kinds[dead],
        clusters=[],
    )
    own = [
        replace(
            p,
            initial_box=base.initial_box,
            settings=base.settings,
            outliers_tolerated=base.outliers_tolerated,
        )
        for p in parts
    ]
    return SearchResult.merge([kept, *own])
