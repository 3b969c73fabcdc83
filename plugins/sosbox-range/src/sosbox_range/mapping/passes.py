"""One search of one beacon with the settings as given (the step every mapping repeats).

A plan checks each beacon once and prepares its search (:func:`plan_beacon`: the
initial box, the problem moved near the origin, the settings with the model's
resolution); :func:`search_pass` starts from those inputs when they fit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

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
from sosbox_range.models.range_models import Corners, RangeModel

if TYPE_CHECKING:
    from sosbox.plugin_api import ProgressCallback

FloatArray = NDArray[np.float64]

__all__ = [
    "PlannedBeacon",
    "SearchInputs",
    "as_truth",
    "check_beacon",
    "check_beacon_resolution",
    "check_measurements",
    "plan_beacon",
    "position_clusters",
    "prepare_search",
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


@dataclass(frozen=True)
class SearchInputs:
    """What one search of a beacon starts from, prepared once (:func:`plan_beacon`).

    Attributes
    ----------
    positions, ranges
        The measurements it was prepared from (ranges scaled by a known scale).
    model, box, settings
        The model, the given box (None: the model's default box) and the
        settings (with the model's resolution) it was prepared for.
    lo, hi
        The initial box, with the extra unknowns.
    local
        The problem moved near the origin (:func:`~sosbox.plugin_api.recentre`).
    local_lo, local_hi
        ``local``'s box with the extra unknowns: what is searched.

    The family template is not kept: it is built once per process
    (:meth:`~sosbox_range.models.range_models.RangeModel.template`), and inputs
    sent to a worker must not carry one to rebuild there.
    """

    positions: FloatArray
    ranges: FloatArray
    model: RangeModel
    box: Corners | None
    settings: Settings
    lo: FloatArray
    hi: FloatArray
    local: Recentred
    local_lo: FloatArray
    local_hi: FloatArray

    def fits(self, beacon: BeaconData, options: MapOptions, settings: Settings) -> bool:
        """Whether these are the inputs of a search of ``beacon`` with ``options`` and ``settings``.

        Equal settings give equal budgets, so the initial box is the same too.
        """
        return (
            settings == self.settings
            and options.model == self.model
            and options.box == self.box
            and np.array_equal(beacon.ranges, self.ranges)
            and np.array_equal(beacon.positions, self.positions)
        )


@dataclass(frozen=True)
class PlannedBeacon(BeaconData):
    """A beacon of a checked plan: its measurements, and its search prepared (None: not).

    :func:`search_pass` uses ``prepared`` when it :meth:`~SearchInputs.fits`
    the search asked for, and prepares the search itself otherwise.
    """

    prepared: SearchInputs | None = None


def prepare_search(
    beacon: BeaconData, options: MapOptions, budget: int, settings: Settings
) -> SearchInputs:
    """The inputs of a search of ``beacon`` (ranges scaled already) tolerating ``budget``.

    The initial box is the given position box or the model's default box for
    ``budget`` (:meth:`~sosbox_range.models.range_models.RangeModel.default_box`), with the
    unknowns' intervals; the measurements and that box are moved near the origin.
    """
    model, dim = options.model, beacon.dim
    if options.box is None:
        lo, hi = model.default_box(beacon.positions, beacon.ranges, budget)
    elif len(options.box[0]) != dim:
        raise ConfigError(
            f"box has {len(options.box[0])} axes but the measurements are {dim}D "
            f"({2 * dim} numbers needed)"
        )
    else:
        lo, hi = model.with_unknowns(*options.box)
    theta = model.parameters(beacon.positions, beacon.ranges)
    local = recentre(theta, model.axes(dim, theta.shape[1]), lo[:dim], hi[:dim])
    local_lo, local_hi = model.with_unknowns(local.lo, local.hi)
    return SearchInputs(
        beacon.positions,
        beacon.ranges,
        model,
        options.box,
        settings,
        lo,
        hi,
        local,
        local_lo,
        local_hi,
    )


def plan_beacon(beacon: BeaconData, options: MapOptions) -> PlannedBeacon:
    """``beacon`` checked (:func:`check_measurements`) with its sosbox search prepared.

    The search is prepared for a fixed budget only; with ``options.auto_outliers``
    the budget-0 box is checked for its resolution but not kept.

    Raises
    ------
    DataError
        Too few measurements for the budget, or positions not distinct.
    ConfigError
        A box of another dimension, or a resolution finer than the
        floating-point grid of the box (:func:`~sosbox.plugin_api.check_resolution`).
    """
    budget = check_measurements(beacon, options)
    if options.method != "sosbox":
        return PlannedBeacon(beacon.id, beacon.positions, beacon.ranges)
    inputs = _checked_inputs(beacon, options, budget)
    kept = inputs if options.auto_outliers is None else None
    return PlannedBeacon(beacon.id, beacon.positions, beacon.ranges, kept)


def check_beacon(beacon: BeaconData, options: MapOptions) -> None:
    """Refuse a beacon that cannot be searched with its budget or at its resolution."""
    plan_beacon(beacon, options)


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
    _checked_inputs(beacon, options, budget)


def _checked_inputs(beacon: BeaconData, options: MapOptions, budget: int) -> SearchInputs:
    """The search of ``beacon`` prepared for ``budget``, its resolution checked."""
    settings = with_model_resolution(options.settings, options.model, beacon.dim)
    inputs = prepare_search(scaled(beacon, options.range_scale), options, budget, settings)
    try:
        names = options.model.template(beacon.dim).variables
        check_resolution(settings, inputs.local_lo, inputs.local_hi, "", names)
    except ConfigError as exc:
        raise ConfigError(f"beacon {beacon.id!r}: {exc}") from None
    return inputs


def search_pass(
    beacon: BeaconData,
    opts: MapOptions,
    settings: Settings,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None = None,
    run: Callable[..., SearchResult] = search,
) -> BeaconResult:
    """One search of ``beacon`` with ``opts.model`` and ``settings`` as given, by ``run``.

    The beacon is trusted: :func:`check_measurements` has passed.  A beacon
    of a plan brings its prepared inputs (:class:`PlannedBeacon`), used when
    they fit; otherwise they are prepared here (:func:`prepare_search`).
    """
    model, dim = opts.model, beacon.dim
    inputs = beacon.prepared if isinstance(beacon, PlannedBeacon) else None
    if inputs is None or not inputs.fits(beacon, opts, settings):
        inputs = prepare_search(beacon, opts, settings.budget(len(beacon)), settings)
    lo, hi, local = inputs.lo, inputs.hi, inputs.local
    result = run(
        model.template(dim),
        local.parameters,
        (inputs.local_lo, inputs.local_hi),
        settings=settings,
        progress=progress,
    )
    if local.moved:
        result = result.translated(np.concatenate([local.origin, np.zeros(len(lo) - dim)]))
    n, name = len(beacon), model.family(dim)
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
