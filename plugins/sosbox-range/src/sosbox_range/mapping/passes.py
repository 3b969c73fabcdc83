"""One search of one beacon with the settings as given (the step every mapping repeats)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from typing import TYPE_CHECKING

import numpy as np

from sosbox.plugin_api import (
    Cluster,
    ConfigError,
    LeafKind,
    Recentred,
    SearchResult,
    Settings,
    check_resolution,
    recentre,
    search,
)
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.mapping.status import status_of
from sosbox_range.models.bounds import check_distinct_positions, check_enough_measurements
from sosbox_range.models.range_models import RangeModel

if TYPE_CHECKING:
    from sosbox.plugin_api import ProgressCallback

__all__ = [
    "as_truth",
    "check_beacon",
    "check_beacon_resolution",
    "check_measurements",
    "position_clusters",
    "scaled",
    "search_pass",
    "with_model_resolution",
]


def with_model_resolution(settings: Settings, model: RangeModel, dim: int) -> Settings:
    """``settings`` with ``min_width`` from ``model`` unless it is set already."""
    widths = model.min_width(dim)
    if settings.min_width is not None or widths is None:
        return settings
    return replace(settings, min_width=widths)


def scaled(beacon: BeaconData, scale: float | None) -> BeaconData:
    """``beacon`` with its ranges multiplied by a known ``scale`` (None: unchanged)."""
    if scale is None:
        return beacon
    return replace(beacon, ranges=np.asarray(beacon.ranges * scale, dtype=np.float64))


def as_truth(truth: Sequence[float] | None) -> tuple[float, ...] | None:
    return None if truth is None else tuple(float(v) for v in truth)


def _initial_box(
    beacon: BeaconData, options: MapOptions, budget: int
) -> tuple[np.ndarray, np.ndarray]:
    """The searched box: the given position box or the model's default, with its unknowns."""
    model, dim = options.model, beacon.dim
    if options.box is None:
        return model.default_box(beacon.positions, beacon.ranges, budget)
    if len(options.box[0]) != dim:
        raise ConfigError(
            f"box has {len(options.box[0])} axes but the measurements are {dim}D "
            f"({2 * dim} numbers needed)"
        )
    return model.with_unknowns(*options.box)


def _searched(
    beacon: BeaconData, options: MapOptions, budget: int
) -> tuple[np.ndarray, np.ndarray, Recentred]:
    """The initial box, and the beacon's problem moved near the origin (what is searched)."""
    lo, hi = _initial_box(beacon, options, budget)
    model, dim = options.model, beacon.dim
    theta = model.parameters(beacon.positions, beacon.ranges)
    return lo, hi, recentre(theta, model.axes(dim, theta.shape[1]), lo[:dim], hi[:dim])


def check_beacon(beacon: BeaconData, options: MapOptions) -> None:
    """Refuse a beacon that cannot be searched with its budget or at its resolution."""
    budget = check_measurements(beacon, options)
    if options.method == "sosbox":
        check_beacon_resolution(beacon, options, budget)


def check_measurements(beacon: BeaconData, options: MapOptions) -> int:
    """Refuse a beacon with too few measurements for its budget, or positions not distinct.

    Returns the budget checked (0 with ``options.auto_outliers``: every pass
    of the tuned budget leaves ``dim + 1`` ranges, see
    :func:`~sosbox_range.mapping.budget.first_pass_budgets`).
    """
    budget = 0 if options.auto_outliers is not None else options.settings.budget(len(beacon))
    check_enough_measurements(beacon.id, len(beacon), budget, beacon.dim)
    check_distinct_positions(beacon.id, beacon.positions, beacon.dim)
    return budget


def check_beacon_resolution(beacon: BeaconData, options: MapOptions, budget: int) -> None:
    """Refuse, before any search, a resolution finer than the floating-point grid of its box."""
    data = scaled(beacon, options.range_scale)
    *_, local = _searched(data, options, budget)
    settings = with_model_resolution(options.settings, options.model, beacon.dim)
    names = options.model.template(beacon.dim).variables
    try:
        check_resolution(settings, *options.model.with_unknowns(local.lo, local.hi), "", names)
    except ConfigError as exc:
        raise ConfigError(f"beacon {beacon.id!r}: {exc}") from None


def search_pass(
    beacon: BeaconData,
    opts: MapOptions,
    settings: Settings,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None = None,
    run: Callable[..., SearchResult] = search,
) -> BeaconResult:
    """One search of ``beacon`` with ``opts.model`` and ``settings`` as given, by ``run``.

    The beacon is trusted: :func:`check_measurements` has passed.
    """
    model = opts.model
    n, dim = len(beacon), beacon.dim
    budget = settings.budget(n)
    lo, hi, local = _searched(beacon, opts, budget)
    name = model.family(dim)
    local_lo, local_hi = model.with_unknowns(local.lo, local.hi)
    result = run(
        model.template(dim),
        local.parameters,
        (local_lo, local_hi),
        settings=settings,
        progress=progress,
    )
    if local.moved:
        result = result.translated(np.concatenate([local.origin, np.zeros(len(lo) - dim)]))
    clusters = position_clusters(result, dim) if model.extra_unknowns else result.clusters
    best = clusters[0] if clusters else None
    status, message = status_of(result, clusters, result.outliers_tolerated, n, dim)
    kinds = {kind.label: int(np.sum(result.leaf_kinds == kind)) for kind in LeafKind}
    initial, _ = model.split((tuple(map(float, lo)), tuple(map(float, hi))))
    box, extras = (None, {}) if best is None else model.split((best.lo, best.hi))
    return BeaconResult(
        id=beacon.id,
        dim=dim,
        family=name,
        n_measurements=n,
        outliers_tolerated=result.outliers_tolerated,
        initial_box=initial,
        box=box,
        outliers=None if best is None else best.outliers,
        clusters=tuple(clusters),
        leaves=result.n_leaves,
        leaf_kinds=kinds,
        status=status,
        message=message,
        stop_reason=result.stop_reason,
        stats=asdict(result.stats),
        elapsed=result.elapsed,
        truth=as_truth(truth),
        search=result,
        extras=extras,
        unknowns=_certified_unknowns(result, model, dim),
        cluster_kinds=tuple(result.cluster_kind(c) for c in clusters),
    )


def position_clusters(result: SearchResult, dim: int) -> list[Cluster]:
    """The clusters of the leaves' position projection, each with its hull on every axis.

    With an extra unknown (the scale) the consistent set is a ridge along
    which position and ``s`` trade off; leaves at neighbouring positions but
    different ``s`` need not touch, so clusters of the full space split one
    place into pieces.  Leaves are joined when their positions are within one
    leaf width (the largest position width of a resolved leaf): gaps narrower
    than the paving's resolution say nothing about a second place.
    """
    resolved = result.leaf_kinds == LeafKind.RESOLVED
    widths = (result.leaves_hi - result.leaves_lo)[resolved, :dim]
    gap = float(widths.max()) if widths.size else None
    plane = result.project(range(dim), gap=gap)
    lifted = []
    for c in plane.clusters:
        members = list(c.leaves)
        lifted.append(
            replace(
                c,
                lo=tuple(float(v) for v in result.leaves_lo[members].min(axis=0)),
                hi=tuple(float(v) for v in result.leaves_hi[members].max(axis=0)),
            )
        )
    return lifted


def _certified_unknowns(
    result: SearchResult, model: RangeModel, dim: int
) -> dict[str, tuple[float, float]]:
    """Each extra unknown's interval over the surviving leaves (none survive: left out)."""
    out = {}
    for k, unknown in enumerate(model.extra_unknowns):
        interval = result.surviving_interval(dim + k)
        if interval is not None:
            out[unknown.name] = interval
    return out
