"""One beacon: its sosbox search (fixed or tuned budget, whole or split) or its baseline."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from sosbox.plugin_api import SearchResult, Settings, search, search_split
from sosbox_range.estimators.registry import Start, get_estimator
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.budget import search_tuned
from sosbox_range.mapping.choices import choose_for_beacon
from sosbox_range.mapping.deadline import Deadline
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.passes import (
    check_measurements,
    scaled,
    search_pass,
    with_model_resolution,
)
from sosbox_range.mapping.point_estimate import PointEstimate, estimate_in_box
from sosbox_range.mapping.results import BeaconOutcome, BeaconResult
from sosbox_range.mapping.tighten import search_tightened

if TYPE_CHECKING:
    from sosbox.plugin_api import ProgressCallback

__all__ = ["map_beacon", "map_checked", "search_beacon", "search_beacon_split"]


def search_beacon(
    beacon: BeaconData,
    options: MapOptions | None = None,
    truth: Sequence[float] | None = None,
    progress: ProgressCallback | None = None,
) -> BeaconResult:
    """Search one beacon's box with ``options.model`` (whatever ``options.method``).

    The model's resolution (:meth:`~sosbox_range.models.range_models.RangeModel.min_width`)
    applies unless the settings set ``min_width``; the ranges are multiplied
    by ``options.range_scale`` if given; with ``options.auto_outliers`` the
    budget is tuned on the data first (:func:`tuned_budget`).  ``progress``
    receives every search's level reports (:func:`sosbox.search`).

    Raises
    ------
    DataError
        If fewer than ``dim + 1`` measurements remain after the outlier budget.
    ConfigError
        If the initial box does not have ``dim`` axes, or a setting is invalid.
    """
    opts = options or MapOptions()
    check_measurements(beacon, opts)
    return _search_checked(beacon, opts, truth, progress)


def _search_checked(
    beacon: BeaconData,
    options: MapOptions,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None = None,
) -> BeaconResult:
    """:func:`search_beacon` of a beacon already checked (:func:`check_measurements`)."""
    return _search_steps(beacon, options, truth, progress, search)


def _search_steps(
    beacon: BeaconData,
    options: MapOptions,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None,
    run: Callable[..., SearchResult],
) -> BeaconResult:
    """The steps of one beacon's search, every search made by ``run``.

    The known scale applied; the settings ``options.choose`` names chosen
    from the beacon's data; one pass (a fixed budget) or the tuned budget's
    passes, then the final tightening (``options.tighten``), all under one
    deadline; the point estimate inside the box (``options.point_estimate``).
    """
    data = scaled(beacon, options.range_scale)
    chosen = None
    if options.choose:
        choice = choose_for_beacon(data, options.model, options.settings, options.choose)
        options = replace(options, model=choice.model, settings=choice.settings, choose=frozenset())
        chosen = choice.chosen
    settings = with_model_resolution(options.settings, options.model, data.dim)
    if options.auto_outliers is not None:
        result = search_tuned(data, options, settings, truth, progress, run, options.tighten)
    elif options.tighten:
        deadline = Deadline.start(settings)
        result = search_tightened(data, options, settings, truth, progress, run, deadline)
    else:
        result = search_pass(data, options, settings, truth, progress, run)
    if options.point_estimate and result.box is not None:
        result = replace(result, point=_point_estimate(data, options, result).to_dict())
    return replace(result, chosen=chosen)


def _point_estimate(beacon: BeaconData, options: MapOptions, result: BeaconResult) -> PointEstimate:
    """The robust fit inside ``result``'s box and its cluster's interval of ``s``."""
    assert result.box is not None
    scale = result.extras.get("s") if options.model.extra_unknowns else None
    lo, hi = result.box
    return estimate_in_box(beacon, lo, hi, options.error_bound, scale)


def search_beacon_split(
    beacon: BeaconData,
    options: MapOptions | None = None,
    truth: Sequence[float] | None = None,
    *,
    pieces: int = 2,
    executor: Executor | None = None,
) -> BeaconResult:
    """:func:`search_beacon` with every search split into ``pieces`` subtrees on ``executor``.

    For one large search (a fine ``min_size``): the first levels and the
    merge run here, the subtrees as ``pieces`` tasks of ``executor`` (in
    this process if None), through :func:`sosbox.plugin_api.search_split`;
    the family travels by its registered name.  The result is that of
    :func:`search_beacon` (the same leaves, clusters, box and status) unless
    a guard fires; with ``options.auto_outliers`` each pass is split, one
    after the other, since the second pass's budget depends on the whole of
    the first.  ``elapsed`` is wall time.
    """
    opts = options or MapOptions()
    check_measurements(beacon, opts)

    def run(
        family: Any, parameters: Any, box: Any, *, settings: Settings, progress: Any = None
    ) -> SearchResult:
        # A split search reports no levels: its pieces may run anywhere.
        name = family.name if executor is not None else family
        return search_split(name, parameters, box, pieces, executor=executor, settings=settings)

    return _search_steps(beacon, opts, truth, None, run)


def _search_start(
    beacon: BeaconData,
    options: MapOptions,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None = None,
) -> Start:
    """The start of a refining estimator: the centre of the sosbox box, else Trilat."""
    sosbox_options = replace(options, method="sosbox", method_options={})
    first = _search_checked(beacon, sosbox_options, truth, progress)
    if first.estimate is not None:
        point, origin = first.estimate, "sosbox box centre"
    else:
        trilat = get_estimator("trilat").estimate(beacon)
        point, origin = trilat.point or (), "trilat"
    details = {
        "start": origin,
        "start_box": None if first.box is None else {"lo": first.box[0], "hi": first.box[1]},
        "start_status": first.status,
    }
    return Start(tuple(point), details, first.outliers_tolerated, first.elapsed)


def map_beacon(
    beacon: BeaconData,
    options: MapOptions | None = None,
    truth: Sequence[float] | None = None,
    progress: ProgressCallback | None = None,
) -> BeaconOutcome:
    """Map one beacon: :func:`search_beacon`, or the estimator of ``options.method``.

    A refining estimator (``robust-lm``) without ``method_options["x0"]`` starts
    from the centre of the sosbox box (Trilat's estimate when there is none).
    ``progress`` receives the level reports of the sosbox searches.

    Raises
    ------
    DataError, ConfigError
        As :func:`search_beacon`; ConfigError for an invalid method option.
    """
    opts = options or MapOptions()
    if opts.method == "sosbox" or _starts_from_sosbox(opts):
        check_measurements(beacon, opts)
    return map_checked(beacon, opts, truth, progress)


def map_checked(
    beacon: BeaconData,
    options: MapOptions,
    truth: Sequence[float] | None = None,
    progress: ProgressCallback | None = None,
) -> BeaconOutcome:
    """:func:`map_beacon` of a beacon of a checked plan (:mod:`sosbox_range.mapping.plan`)."""
    if options.method == "sosbox":
        return _search_checked(beacon, options, truth, progress)
    start = None
    if _starts_from_sosbox(options):
        start = _search_start(beacon, options, truth, progress)
    data = scaled(beacon, options.range_scale)
    return get_estimator(options.method).estimate(
        data,
        options.method_options,
        truth,
        start,
        model=options.model,
        range_scale=options.range_scale,
    )


def _starts_from_sosbox(options: MapOptions) -> bool:
    """Whether the estimator of ``options`` starts from the sosbox box (no ``x0`` given)."""
    estimator = get_estimator(options.method)
    return estimator.refines and "x0" not in options.method_options
