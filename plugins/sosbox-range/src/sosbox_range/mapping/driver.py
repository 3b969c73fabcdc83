"""The Python API: map one or all beacons and get the results as dataclasses.

>>> from sosbox_range import load_measurements, load_truth, map_beacons, plaza1
>>> data = plaza1()
>>> result = map_beacons(load_measurements(data.ranges), truth=load_truth(data.beacons),
...                      outlier_fraction=0.1, error_bound=4.0)      # doctest: +SKIP
>>> [(b.id, b.size, b.contains_truth) for b in result.beacons]      # doctest: +SKIP

Each beacon is one :func:`sosbox.search` over its own measurements with the
:class:`~sosbox_range.models.range_models.RangeModel` of the options, started from the
model's default box (or a given box); a baseline ``method`` is run by its
:class:`~sosbox_range.estimators.registry.Estimator` instead.  Searches are
deterministic, so mapping the beacons in parallel (``jobs > 1``: worker
processes, or any ``executor``) gives the same results.

A beacon whose task raises gets ``status="error"`` with the message, and the
others are mapped (``fail_fast=True`` stops at the first instead).  With
``jobs > 1`` a script must call :func:`map_beacons` under ``if __name__ ==
"__main__":``, since the worker processes import the main module::

    if __name__ == "__main__":
        result = map_beacons(data, jobs=2)
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import BrokenExecutor, Executor, Future, as_completed
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from sosbox.plugin_api import (
    LEAF_KINDS,
    Box,
    Cluster,
    ConfigError,
    DataError,
    PluginError,
    Recentred,
    SearchResult,
    Settings,
    SosboxError,
    check_resolution,
    get_registry,
    make_backend,
    non_negative,
    points_in_boxes,
    positive,
    recentre,
    search,
    search_split,
)
from sosbox_range.estimators.registry import ESTIMATORS, EstimateResult, Start, get_estimator
from sosbox_range.io.measurements import BeaconData, Measurements
from sosbox_range.models.bounds import (
    check_distinct_positions,
    check_enough_measurements,
    min_measurements,
)
from sosbox_range.models.range_models import Corners, RangeModel, model_for
from sosbox_range.parallel.workers import (
    ProcessPerTask,
    UnguardedMainError,
    WorkerError,
    WorkerLostError,
    exit_if_bootstrapping,
    in_daemon,
    resolve_jobs,
)

if TYPE_CHECKING:
    from sosbox.plugin_api import LevelReport, ProgressCallback

__all__ = [
    "METHODS",
    "BeaconError",
    "BeaconOutcome",
    "BeaconResult",
    "MapOptions",
    "MappingResult",
    "check_names",
    "map_beacon",
    "map_beacons",
    "search_beacon",
    "search_beacon_split",
    "summary",
]


class BeaconError(SosboxError):
    """One beacon's task raised a SosboxError and the mapping stopped (``fail_fast``)."""

    def __init__(self, beacon: str, error: BaseException) -> None:
        text, prefix = str(error), f"beacon {beacon!r}: "
        super().__init__(text if text.startswith(prefix) else prefix + text)
        self.beacon = beacon


#: Settings fields whose values are names looked up in the plugin registry.
_NAMED = {"backend": "backends", "split": "splits", "fallback_split": "splits"}

#: Mapping methods: the sosbox search and the point-estimate baselines of
#: :data:`sosbox_range.estimators.registry.ESTIMATORS`.
METHODS = ("sosbox", *ESTIMATORS)


@dataclass(frozen=True, init=False)
class MapOptions:
    """Everything that determines a mapping result.

    Attributes
    ----------
    settings
        The search settings (backend, split, outlier fraction, min_size, guards).
    model
        The range model searched: :class:`~sosbox_range.models.range_models.ExactRange` (the
        reference paper's), :class:`~sosbox_range.models.range_models.BoundedError` or
        :class:`~sosbox_range.models.range_models.ScaledRange` (an unknown scale ``s``).  By
        default the one ``error_bound`` selects: bounded error when ``e > 0``.
    box
        Initial position box ``(lo, hi)`` for every beacon, or None for the
        model's default box derived from each beacon's measurements.
    method
        One of :data:`METHODS`: ``sosbox`` (the guaranteed box search) or a
        point-estimate baseline (``robust-lm`` starts from the sosbox box).
    method_options
        Options of the baseline (e.g. ``{"cell": 0.25}``); invalid ones raise
        ConfigError.
    range_scale
        A known scale ``S``: every range is multiplied by ``S`` before the
        (exact or bounded) model sees it.  The result is then guaranteed only
        conditionally on ``s = S``; None (default) leaves the ranges as read.
        Not with :class:`~sosbox_range.models.range_models.ScaledRange`, which searches ``s``.
    auto_outliers
        ``K`` of the data-tuned outlier budget (``--outliers auto:K``), or None
        for ``settings.outlier_fraction``: see :func:`tuned_budget`.
    """

    settings: Settings
    model: RangeModel
    box: Corners | None
    method: str
    method_options: Mapping[str, Any]
    range_scale: float | None
    auto_outliers: float | None

    def __init__(
        self,
        settings: Settings | None = None,
        error_bound: float = 0.0,
        box: Corners | None = None,
        method: str = "sosbox",
        method_options: Mapping[str, Any] | None = None,
        *,
        model: RangeModel | None = None,
        range_scale: float | None = None,
        auto_outliers: float | None = None,
    ) -> None:
        e = error_bound
        wanted = "a finite number >= 0"
        non_negative(e, "error_bound", wanted=wanted, bound=wanted, is_normal=True)
        if model is not None and e and float(e) != model.error_bound:
            raise ConfigError(
                f"error_bound {e!r} contradicts the model's error bound {model.error_bound!r}"
            )
        if method not in METHODS:
            raise ConfigError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")
        options = dict(method_options or {})
        if method != "sosbox":
            get_estimator(method).check(options)
        if box is not None:
            checked = Box.from_bounds(*box)
            box = (checked.lo, checked.hi)
        object.__setattr__(self, "settings", settings if settings is not None else Settings())
        object.__setattr__(self, "model", model if model is not None else model_for(float(e)))
        object.__setattr__(self, "box", box)
        object.__setattr__(self, "method", method)
        object.__setattr__(self, "method_options", options)
        object.__setattr__(self, "range_scale", _check_range_scale(range_scale, self.model))
        object.__setattr__(self, "auto_outliers", _check_auto(auto_outliers))

    @property
    def error_bound(self) -> float:
        """The model's error bound ``e`` (0: the exact-range model)."""
        return self.model.error_bound

    @classmethod
    def create(
        cls,
        settings: Settings | None = None,
        error_bound: float = 0.0,
        box: Sequence[Sequence[float]] | None = None,
        method: str = "sosbox",
        method_options: Mapping[str, Any] | None = None,
        *,
        model: RangeModel | None = None,
        range_scale: float | None = None,
        auto_outliers: float | None = None,
        **overrides: Any,
    ) -> MapOptions:
        """Options from base settings plus :class:`~sosbox.core.settings.Settings` overrides."""
        resolved = (settings or Settings()).updated(overrides, source="map options")
        corners = None if box is None else (tuple(box[0]), tuple(box[1]))
        return cls(
            resolved,
            error_bound,
            corners,
            method,
            method_options,
            model=model,
            range_scale=range_scale,
            auto_outliers=auto_outliers,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: the search settings plus the model's, ``box`` and the method."""
        out = self.settings.to_dict()
        out.update(self.model.to_dict())
        out["box"] = None if self.box is None else {"lo": self.box[0], "hi": self.box[1]}
        out["method"] = self.method
        out["method_options"] = dict(self.method_options)
        if self.range_scale is not None:
            out["range_scale"] = self.range_scale
        if self.auto_outliers is not None:
            out["outliers"] = {"mode": "auto", "K": self.auto_outliers}
        return out


def _check_range_scale(value: Any, model: RangeModel) -> float | None:
    if value is None:
        return None
    positive(value, "range_scale", wanted="a finite number > 0", is_normal=True)
    if model.extra_unknowns:
        raise ConfigError(
            f"a known range_scale cannot be combined with the {model.name} model, "
            "which searches the scale"
        )
    return float(value)


def _check_auto(value: Any) -> float | None:
    if value is None:
        return None
    return non_negative(value, "auto_outliers K", wanted="a finite number >= 0")


@dataclass(frozen=True)
class BeaconResult:
    """The sosbox search result of one beacon.

    ``box`` is the position hull of the best cluster of the paving (None when
    no box is consistent with all but ``outliers_tolerated`` measurements);
    ``estimate`` is its centre; ``extras`` the intervals of the model's extra
    unknowns over that cluster (``s`` for the scale model).  ``unknowns`` holds
    each extra unknown's certified interval: its projection over every
    surviving leaf (:meth:`~sosbox.engine.result.SearchResult.surviving_interval`),
    which holds every value consistent with all but ``outliers_tolerated``
    ranges.  ``budget`` records the data-tuned outlier budget
    (``c_min``, ``K``, ``tolerated``; None for a fixed fraction).
    ``cluster_kinds`` holds each cluster's kind (``resolved``, ``dead_end``,
    ``unfinished``: :meth:`~sosbox.engine.result.SearchResult.cluster_kind`).  With a truth
    position, ``contains_truth`` says whether the box contains it and
    ``error`` is ``|estimate - truth|`` in metres.
    """

    id: str
    dim: int
    family: str
    n_measurements: int
    outliers_tolerated: int
    initial_box: Corners | None
    box: Corners | None
    outliers: int | None
    clusters: tuple[Cluster, ...]
    leaves: int
    leaf_kinds: dict[str, int]
    status: str
    message: str
    stop_reason: str
    stats: dict[str, int]
    elapsed: float
    truth: tuple[float, ...] | None = None
    search: SearchResult | None = field(default=None, repr=False, compare=False)
    extras: dict[str, tuple[float, float]] = field(default_factory=dict)
    unknowns: dict[str, tuple[float, float]] = field(default_factory=dict)
    budget: dict[str, Any] | None = None
    cluster_kinds: tuple[str, ...] = ()

    @property
    def scale(self) -> tuple[float, float] | None:
        """The certified interval of the scale ``s`` (None without a scale unknown)."""
        return self.unknowns.get("s")

    @property
    def method(self) -> str:
        """``sosbox``."""
        return "sosbox"

    @property
    def size(self) -> float | None:
        """Area (2D) or volume (3D) of ``box``."""
        return None if self.box is None else float(np.prod(np.subtract(self.box[1], self.box[0])))

    @property
    def estimate(self) -> tuple[float, ...] | None:
        """The centre of ``box``."""
        if self.box is None:
            return None
        return tuple((a + b) / 2 for a, b in zip(*self.box, strict=True))

    @property
    def contains_truth(self) -> bool | None:
        """Whether ``box`` contains the truth (None without a truth position)."""
        if self.truth is None:
            return None
        return self.box is not None and _inside(self.truth, self.box)

    @property
    def truth_cluster(self) -> int | None:
        """Index of the first cluster whose hull contains the truth, if any."""
        if self.truth is not None:
            for k, c in enumerate(self.clusters):
                if _inside(self.truth, (c.lo[: self.dim], c.hi[: self.dim])):
                    return k
        return None

    @property
    def error(self) -> float | None:
        """Distance from ``estimate`` to the truth in metres."""
        est = self.estimate
        if self.truth is None or est is None:
            return None
        return float(np.linalg.norm(np.subtract(est, self.truth)))


#: The result of one beacon: a sosbox search or a baseline estimate.
BeaconOutcome = BeaconResult | EstimateResult
BeaconCallback = Callable[[BeaconOutcome], None]
#: ``on_level(beacon_id, report)``: a level of a beacon's search is done.
LevelCallback = Callable[[str, "LevelReport"], None]


def _inside(point: Sequence[float], corners: Corners) -> bool:
    return bool(points_in_boxes(point, corners[0], corners[1]))


@dataclass(frozen=True)
class MappingResult:
    """The results of all mapped beacons, with the options and timings.

    ``total`` is the search time summed over beacons; ``wall`` the elapsed
    wall-clock time of :func:`map_beacons` (smaller than ``total`` with jobs).
    The JSON form is :func:`sosbox_range.output.document.to_dict`.
    """

    source: str
    dim: int
    options: MapOptions
    beacons: tuple[BeaconOutcome, ...]
    total: float
    wall: float
    jobs: int = 1

    def beacon(self, beacon_id: str) -> BeaconOutcome:
        """The result of ``beacon_id``."""
        for b in self.beacons:
            if b.id == str(beacon_id):
                return b
        raise KeyError(beacon_id)


def check_names(settings: Settings, labels: Mapping[str, str] | None = None) -> None:
    """Raise ConfigError naming the option when a backend or split name is unknown."""
    registry = get_registry()
    for key, table in _NAMED.items():
        value = getattr(settings, key)
        if value is None:
            continue
        try:
            getattr(registry, table).get(value)
        except PluginError as exc:
            raise ConfigError(f"{(labels or {}).get(key, key)}: {exc}") from None


#: A best cluster whose leaves fill less of its hull than this is an arc or a ring.
_RING_FILL = 0.25
#: Cells per axis of the grid on which :func:`_fill` projects leaves onto the position.
_FILL_GRID = 64


def _fill(result: SearchResult, cluster: Cluster, dim: int) -> float:
    """The fraction of the cluster's position hull that its leaves cover.

    Without extra unknowns it is the leaves' total size over the hull's.  With
    them (a scale ``s``) the consistent set is a thin ridge along which position
    and ``s`` trade off, filling little of its hull although its position
    projection is solid; so the leaves are projected onto the position axes
    and the covered share of a grid (leaf resolution, at most
    :data:`_FILL_GRID` cells per axis; a cell counts when its centre is
    covered) is measured instead.
    """
    leaves = list(cluster.leaves)
    if result.leaves_lo.shape[1] == dim:
        size = cluster.size
        return float(np.sum(result.leaf_sizes[leaves])) / size if size else 1.0
    lo, hi = result.leaves_lo[leaves, :dim], result.leaves_hi[leaves, :dim]
    origin, width = lo.min(axis=0), hi.max(axis=0) - lo.min(axis=0)
    if np.any(width <= 0.0):
        return 1.0
    cells = np.clip(np.ceil(width / (hi - lo).min(axis=0)), 1, _FILL_GRID).astype(int)
    step = width / cells
    first = np.ceil((lo - origin) / step - 0.5).astype(int)
    last = np.floor((hi - origin) / step - 0.5).astype(int) + 1
    grid = np.zeros(tuple(cells), dtype=bool)
    for a, b in zip(first, last, strict=True):
        grid[tuple(slice(i, j) for i, j in zip(a, b, strict=True))] = True
    return float(grid.mean())


def _status(
    result: SearchResult, clusters: Sequence[Cluster], budget: int, n: int, dim: int
) -> tuple[str, str]:
    best = clusters[0] if clusters else None
    if result.stop_reason != "exhausted":
        return "unfinished", f"stopped by the {result.stop_reason} guard before min_size"
    if best is None:
        return "empty", (
            f"no box is consistent with {n - budget} of the {n} ranges: more outliers "
            "than tolerated or too small an error bound"
        )
    settled = [LEAF_KINDS.index("resolved"), LEAF_KINDS.index("inside")]
    n_resolved = sum(
        bool(np.any(np.isin(result.leaf_kinds[list(c.leaves)], settled))) for c in clusters
    )
    if n_resolved == 0:
        return "dead_end", "no sub-box of the best box survived: the box is above min_size"
    if n_resolved > 1:
        return "ambiguous", f"{n_resolved} separate clusters reached min_size (e.g. a mirror image)"
    filled = _fill(result, best, dim)
    if filled < _RING_FILL:
        return "ambiguous", (
            f"the best box is mostly empty (its leaves fill {filled:.0%} of it): the consistent "
            "set is an arc or a ring, the geometry does not pin the beacon down"
        )
    return "ok", ""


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


def _check_resolution(beacon: BeaconData, options: MapOptions, budget: int) -> None:
    """Refuse, before any search, a resolution finer than the floating-point grid of its box."""
    data = _scaled(beacon, options.range_scale)
    *_, local = _searched(data, options, budget)
    settings = with_model_resolution(options.settings, options.model, beacon.dim)
    names = options.model.template(beacon.dim).variables
    try:
        check_resolution(settings, *options.model.with_unknowns(local.lo, local.hi), "", names)
    except ConfigError as exc:
        raise ConfigError(f"beacon {beacon.id!r}: {exc}") from None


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
    data = _scaled(beacon, opts.range_scale)
    settings = with_model_resolution(opts.settings, opts.model, data.dim)
    if opts.auto_outliers is None:
        return _search(data, opts, settings, truth, progress)
    return _search_tuned(data, opts, settings, truth, progress)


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
    data = _scaled(beacon, opts.range_scale)
    settings = with_model_resolution(opts.settings, opts.model, data.dim)

    def run(
        family: Any, parameters: Any, box: Any, *, settings: Settings, progress: Any = None
    ) -> SearchResult:
        # A split search reports no levels: its pieces may run anywhere.
        name = family.name if executor is not None else family
        return search_split(name, parameters, box, pieces, executor=executor, settings=settings)

    if opts.auto_outliers is None:
        return _search(data, opts, settings, truth, run=run)
    return _search_tuned(data, opts, settings, truth, run=run)


def with_model_resolution(settings: Settings, model: RangeModel, dim: int) -> Settings:
    """``settings`` with ``min_width`` from ``model`` unless it is set already."""
    widths = model.min_width(dim)
    if settings.min_width is not None or widths is None:
        return settings
    return replace(settings, min_width=widths)


def _scaled(beacon: BeaconData, scale: float | None) -> BeaconData:
    """``beacon`` with its ranges multiplied by a known ``scale`` (None: unchanged)."""
    if scale is None:
        return beacon
    return replace(beacon, ranges=np.asarray(beacon.ranges * scale, dtype=np.float64))


#: The first pass of ``auto_outliers`` tolerates this share of the ranges ...
AUTO_FIRST_FRACTION = 0.1
#: ... doubled while no leaf survives, up to this share.
AUTO_MAX_FRACTION = 0.5
#: ``K`` of ``--outliers auto`` without ``:K``.
AUTO_K = 4.0


def auto_tolerated(c_min: int, k: float) -> int:
    """The tuned budget ``c_min + ceil(K sqrt(c_min + 1))``."""
    return c_min + math.ceil(k * math.sqrt(c_min + 1))


def fraction_for(count: int, n: int) -> float:
    """An ``outlier_fraction`` whose budget for ``n`` ranges is exactly ``count``.

    ``(count + 0.5) / n``: ``Settings.budget`` floors ``fraction * n``, half a
    measurement away from either integer (checked).
    """
    fraction = (count + 0.5) / n
    if not 0 <= count < n or Settings(outlier_fraction=fraction).budget(n) != count:
        raise SosboxError(f"no outlier fraction gives a budget of {count} of {n} ranges")
    return fraction


def _max_tolerated(n: int, dim: int) -> int:
    """The largest budget that leaves ``dim + 1`` trusted ranges."""
    return max(n - min_measurements(dim), 0)


def first_pass_budgets(n: int, dim: int) -> list[int]:
    """The budgets the first pass tries in turn: 10 % of ``n``, doubled up to 50 %."""
    top = min(math.floor(AUTO_MAX_FRACTION * n), _max_tolerated(n, dim))
    count = min(math.ceil(AUTO_FIRST_FRACTION * n), top)
    counts = [count]
    while counts[-1] < top:
        counts.append(min(2 * max(counts[-1], 1), top))
    return counts


def tuned_budget(
    beacon: BeaconData,
    options: MapOptions,
    settings: Settings,
    progress: ProgressCallback | None = None,
    run: Callable[..., SearchResult] = search,
) -> tuple[dict[str, Any], BeaconResult]:
    """The data-tuned outlier budget of ``beacon`` and the first pass that chose it.

    A first search tolerates :data:`AUTO_FIRST_FRACTION` of the ranges,
    doubled while no leaf survives (up to :data:`AUTO_MAX_FRACTION`, at most
    all but ``dim + 1``).  Every surviving leaf carries a certified count of
    ranges inconsistent with it; their minimum ``c_min`` bounds from below the
    outliers of every point (a point outside the leaves has more than the
    pass's budget, which is ``>= c_min``).  The first pass splits every
    surviving box down to ``min_size`` (no inside leaves), so ``c_min`` is
    taken over leaves of one resolution.  The budget is ``c_min + ceil(K
    sqrt(c_min + 1))`` (at most all but ``dim + 1`` ranges), ``K =
    options.auto_outliers``.  ``c_min`` and ``tolerated`` are None when no leaf
    survives the last first pass.
    """
    n, dim = len(beacon), beacon.dim
    k = options.auto_outliers if options.auto_outliers is not None else AUTO_K
    for count in first_pass_budgets(n, dim):
        # A uniform paving: an inside leaf would be coarse and certify fewer outliers,
        # so c_min would depend on where the search stopped splitting.
        first_settings = replace(
            settings, outlier_fraction=fraction_for(count, n), inner_boxes=False
        )
        first = _search(beacon, options, first_settings, None, progress, run)
        assert first.search is not None
        c_min = _fewest_outliers(first.search)
        if c_min is not None:
            break
    tolerated = None if c_min is None else min(auto_tolerated(c_min, k), _max_tolerated(n, dim))
    info = {"c_min": c_min, "K": k, "tolerated": tolerated, "first_pass": count}
    return info, first


def _fewest_outliers(result: SearchResult) -> int | None:
    """The fewest certified outliers over the surviving (not dead-end) leaves."""
    alive = result.leaf_kinds != LEAF_KINDS.index("dead_end")
    return int(result.leaf_outliers[alive].min()) if alive.any() else None


def _search_tuned(
    beacon: BeaconData,
    options: MapOptions,
    settings: Settings,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None = None,
    run: Callable[..., SearchResult] = search,
) -> BeaconResult:
    """:func:`_search` with the budget of :func:`tuned_budget` (the first pass if empty)."""
    info, first = tuned_budget(beacon, options, settings, progress, run)
    if info["tolerated"] is None:
        return replace(first, truth=_truth(truth), budget=info)
    fraction = fraction_for(info["tolerated"], len(beacon))
    final = _search(
        beacon, options, replace(settings, outlier_fraction=fraction), truth, progress, run
    )
    return replace(final, budget=info, elapsed=first.elapsed + final.elapsed)


def _truth(truth: Sequence[float] | None) -> tuple[float, ...] | None:
    return None if truth is None else tuple(float(v) for v in truth)


def _search(
    beacon: BeaconData,
    opts: MapOptions,
    settings: Settings,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None = None,
    run: Callable[..., SearchResult] = search,
) -> BeaconResult:
    """One search of ``beacon`` with ``opts.model`` and ``settings`` as given, by ``run``."""
    model = opts.model
    n, dim = len(beacon), beacon.dim
    budget = settings.budget(n)
    check_enough_measurements(beacon.id, n, budget, dim)
    check_distinct_positions(beacon.id, beacon.positions, dim)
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
    clusters = _position_clusters(result, dim) if model.extra_unknowns else result.clusters
    best = clusters[0] if clusters else None
    status, message = _status(result, clusters, result.outliers_tolerated, n, dim)
    kinds = {k: int(np.sum(result.leaf_kinds == i)) for i, k in enumerate(LEAF_KINDS)}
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
        truth=_truth(truth),
        search=result,
        extras=extras,
        unknowns=_certified_unknowns(result, model, dim),
        cluster_kinds=tuple(result.cluster_kind(c) for c in clusters),
    )


def _position_clusters(result: SearchResult, dim: int) -> list[Cluster]:
    """The clusters of the leaves' position projection, each with its hull on every axis.

    With an extra unknown (the scale) the consistent set is a ridge along
    which position and ``s`` trade off; leaves at neighbouring positions but
    different ``s`` need not touch, so clusters of the full space split one
    place into pieces.  Leaves are joined when their positions are within one
    leaf width (the largest position width of a resolved leaf): gaps narrower
    than the paving's resolution say nothing about a second place.
    """
    resolved = result.leaf_kinds == LEAF_KINDS.index("resolved")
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


def _search_start(
    beacon: BeaconData,
    options: MapOptions,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None = None,
) -> Start:
    """The start of a refining estimator: the centre of the sosbox box, else Trilat."""
    sosbox_options = replace(options, method="sosbox", method_options={})
    first = search_beacon(beacon, sosbox_options, truth, progress)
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
    if opts.method == "sosbox":
        return search_beacon(beacon, opts, truth, progress)
    estimator = get_estimator(opts.method)
    start = None
    if estimator.refines and "x0" not in opts.method_options:
        start = _search_start(beacon, opts, truth, progress)
    return estimator.estimate(_scaled(beacon, opts.range_scale), opts.method_options, truth, start)


def _truth_for(
    data: Measurements, truth: Mapping[str, Sequence[float]] | None, selected: bool
) -> dict[str, tuple[float, ...] | None]:
    if truth is None:
        return {b.id: None for b in data.beacons}
    if not selected:
        extra = [k for k in truth if k not in data.ids]
        if extra:
            raise DataError(
                f"truth: beacon {extra[0]!r} has no measurements in {data.source} "
                f"(measured beacons: {', '.join(data.ids)})"
            )
    missing = [b for b in data.ids if b not in truth]
    if missing:
        raise DataError(f"truth: no position for beacon {missing[0]!r}")
    for k in data.ids:
        if len(truth[k]) != data.dim:
            raise DataError(
                f"truth: beacon {k!r} has {len(truth[k])} coordinates, the data is {data.dim}D"
            )
    return {b: tuple(float(v) for v in truth[b]) for b in data.ids}


def map_beacons(
    data: Measurements,
    options: MapOptions | None = None,
    *,
    truth: Mapping[str, Sequence[float]] | None = None,
    beacons: Sequence[str] | None = None,
    jobs: int = 1,
    executor: Executor | None = None,
    on_result: BeaconCallback | None = None,
    keep_search: bool | None = None,
    on_level: LevelCallback | None = None,
    fail_fast: bool = False,
    **overrides: Any,
) -> MappingResult:
    """Map every beacon (or those in ``beacons``) of ``data``.

    Parameters
    ----------
    data
        Measurements from :func:`~sosbox_range.io.measurements.load_measurements`.
    options
        Mapping options; ``overrides`` (``error_bound``, ``model``, ``box``,
        ``method``, ``method_options`` or any Settings field such as
        ``outlier_fraction``) are applied on top.
    truth
        Beacon id -> true position, to evaluate the boxes.
    beacons
        Ids to map, in this order (default: all, in file order).
    jobs
        Beacons mapped in parallel processes (same results as ``jobs=1``; 0:
        as many as the cores this process may use), each beacon in a worker
        process of its own, which then takes the next
        (:class:`~sosbox_range.parallel.workers.ProcessPerTask`).
        A beacon whose process dies (the out-of-memory killer) gets
        ``status="failed"``; the others are kept.  The processes are started
        by forkserver (spawn where there is none, see
        :func:`~sosbox_range.parallel.workers.pool_context`): a script calls this under
        ``if __name__ == "__main__":``, or the mapping stops with
        :class:`~sosbox_range.parallel.workers.UnguardedMainError`.  In a daemonic
        process (a Dask task), which may not start processes, the beacons are
        mapped in this process with a RuntimeWarning.
    executor
        Any :class:`concurrent.futures.Executor` (a process or thread pool,
        dask's ``Client.get_executor()``) to map the beacons with instead, one
        task per beacon; it is not shut down.  A beacon whose task is lost with
        a broken executor gets ``status="failed"``.
    on_result
        Called with each beacon's result as it completes (for progress bars).
    keep_search
        Keep each beacon's :class:`~sosbox.engine.result.SearchResult` (its
        leaves, and the explored boxes a figure draws) in its result.  By
        default it is kept when the beacons are mapped in this process, and
        dropped by workers (``jobs > 1`` or an ``executor``), which send back
        only the :func:`summary` (box, clusters, counts, timing): about 1 kB
        per Plaza1 beacon instead of 40-90 kB.
    on_level
        Called as ``on_level(beacon_id, report)`` after each level of each
        search (a :class:`~sosbox.engine.progress.LevelReport`), for beacons
        mapped in this process only: a worker's searches report nothing.

    fail_fast
        Stop at the first beacon whose task raises: the queued tasks are
        cancelled and the error propagates (a SosboxError as a
        :class:`BeaconError` naming the beacon).  By default such a beacon
        gets ``status="error"`` with the message and the others are mapped.

    Raises
    ------
    ConfigError, DataError
        Before any search, for invalid options or a beacon with too few
        measurements (or positions that are not distinct) for its budget.
    """
    jobs = resolve_jobs(jobs)
    opts = options or MapOptions()
    if overrides:
        model = overrides.pop("model", None)
        error_bound = overrides.pop("error_bound", None)
        if model is None and error_bound is None:
            model = opts.model
        opts = MapOptions.create(
            opts.settings,
            error_bound or 0.0,
            overrides.pop("box", opts.box),
            overrides.pop("method", opts.method),
            overrides.pop("method_options", opts.method_options),
            model=model,
            range_scale=overrides.pop("range_scale", opts.range_scale),
            auto_outliers=overrides.pop("auto_outliers", opts.auto_outliers),
            **overrides,
        )
    check_names(opts.settings)
    chosen = data.select(beacons)
    truths = _truth_for(chosen, truth, selected=beacons is not None)
    if opts.method != "sosbox":  # options of the data's dimension (x0), not per beacon
        get_estimator(opts.method).check(opts.method_options, chosen.dim)
    else:  # the backend and its options, built once here: every beacon uses them
        make_backend(opts.model.template(chosen.dim), opts.settings)
    for b in chosen.beacons:  # fail on bad input before any search runs
        budget = 0 if opts.auto_outliers is not None else opts.settings.budget(len(b))
        check_enough_measurements(b.id, len(b), budget, b.dim)
        check_distinct_positions(b.id, b.positions, b.dim)
        if opts.method == "sosbox":
            _check_resolution(b, opts, budget)
    started = time.perf_counter()
    done: list[BeaconOutcome]
    in_process = executor is None and (jobs == 1 or len(chosen.beacons) == 1)
    keep = in_process if keep_search is None else bool(keep_search)
    if not in_process and executor is None:
        exit_if_bootstrapping()
        if in_daemon():
            warnings.warn(
                f"jobs={jobs} in a daemonic process (e.g. a Dask task), which may not "
                "start processes: the beacons are mapped one after another in this process",
                RuntimeWarning,
                stacklevel=2,
            )
            in_process = True
    if executor is not None:
        done = _run(executor, chosen.beacons, opts, truths, on_result, keep, fail_fast)
    elif in_process:
        done = []
        for b in chosen.beacons:
            progress = None if on_level is None else partial(on_level, b.id)
            done.append(_in_process(b, opts, truths[b.id], keep, fail_fast, progress))
            if on_result is not None:
                on_result(done[-1])
    else:
        pool = ProcessPerTask(jobs)
        try:
            done = _run(pool, chosen.beacons, opts, truths, on_result, keep, fail_fast)
        except BaseException:
            pool.stop()
            raise
        pool.shutdown()
    return MappingResult(
        source=data.source,
        dim=data.dim,
        options=opts,
        beacons=tuple(done),
        total=sum(r.elapsed for r in done),
        wall=time.perf_counter() - started,
        jobs=jobs,
    )


def _run(
    executor: Executor,
    beacons: Sequence[BeaconData],
    options: MapOptions,
    truths: Mapping[str, tuple[float, ...] | None],
    on_result: BeaconCallback | None,
    keep_search: bool,
    fail_fast: bool = False,
) -> list[BeaconOutcome]:
    """Map each beacon as a task of ``executor``; results in beacon order.

    ``on_result`` sees them as they complete.  On any exception (an interrupt,
    or a task's error with ``fail_fast``) the tasks not started yet are
    cancelled before it propagates.
    """
    tasks: dict[Future[BeaconOutcome], int] = {}
    try:
        for k, b in enumerate(beacons):
            tasks[executor.submit(_map_task, b, options, truths[b.id], keep_search)] = k
        results: list[BeaconOutcome | None] = [None] * len(beacons)
        for future in as_completed(tasks):
            k = tasks[future]
            results[k] = res = _outcome(future, beacons[k], options, fail_fast)
            if on_result is not None:
                on_result(res)
    except BaseException:
        for future in tasks:
            future.cancel()
        raise
    return [r for r in results if r is not None]


def summary(result: BeaconOutcome) -> BeaconOutcome:
    """``result`` without its search (leaves, explored boxes) and its clusters' leaf indices.

    What a worker sends back: everything the JSON, the table and the status
    need.  Estimates (no search) are returned as they are.
    """
    if not isinstance(result, BeaconResult) or result.search is None:
        return result
    clusters = tuple(replace(c, leaves=()) for c in result.clusters)
    return replace(result, search=None, clusters=clusters)


def _map_task(
    beacon: BeaconData,
    options: MapOptions,
    truth: Sequence[float] | None,
    keep_search: bool,
    progress: ProgressCallback | None = None,
) -> BeaconOutcome:
    """One beacon's task: :func:`map_beacon`, then :func:`summary` unless ``keep_search``.

    ``progress`` is given in this process only; a worker's task calls
    :func:`map_beacon` with the three arguments it always had.
    """
    if progress is None:
        result = map_beacon(beacon, options, truth)
    else:
        result = map_beacon(beacon, options, truth, progress)
    return result if keep_search else summary(result)


def _in_process(
    beacon: BeaconData,
    options: MapOptions,
    truth: Sequence[float] | None,
    keep_search: bool,
    fail_fast: bool,
    progress: ProgressCallback | None = None,
) -> BeaconOutcome:
    """:func:`_map_task` in this process, an ``error`` result if it raises (see :func:`_error`)."""
    try:
        return _map_task(beacon, options, truth, keep_search, progress)
    except Exception as exc:
        return _error(beacon, options, exc, fail_fast)


def _outcome(
    future: Future[BeaconOutcome], beacon: BeaconData, options: MapOptions, fail_fast: bool = False
) -> BeaconOutcome:
    """The result of a finished task: ``failed`` if its worker was lost, ``error`` if it raised."""
    try:
        return future.result()
    except UnguardedMainError:
        raise
    except WorkerLostError as exc:
        how = f"the worker process mapping this beacon {exc.how}; no result"
        return _failed(beacon, options, how)
    except BrokenExecutor as exc:
        how = f"the executor mapping this beacon broke ({exc}); no result"
        return _failed(beacon, options, how)
    except WorkerError as exc:
        raise SosboxError(f"beacon {beacon.id!r}: {exc}") from None
    except Exception as exc:
        return _error(beacon, options, exc, fail_fast)


def _error(
    beacon: BeaconData, options: MapOptions, exc: Exception, fail_fast: bool
) -> BeaconOutcome:
    """The ``error`` result of a beacon whose task raised ``exc``; with ``fail_fast``, raise.

    A ConfigError (a setting, shared by every beacon) is raised again at
    once.  A SosboxError's message is the user's (bad data, a setting the beacon
    cannot use), without a leading ``beacon 'ID': `` (the result names the
    beacon); any other exception is named by its type.  Under
    ``fail_fast`` a SosboxError is raised again as a :class:`BeaconError`, any
    other exception as it is.
    """
    if isinstance(exc, ConfigError):  # a setting, every beacon's: the run stops
        raise exc
    if fail_fast:
        if isinstance(exc, SosboxError):
            raise BeaconError(beacon.id, exc) from exc
        raise exc
    if isinstance(exc, SosboxError):
        text = str(exc).removeprefix(f"beacon {beacon.id!r}: ")
    else:
        text = f"{type(exc).__name__}: {exc}"
    return _failed(beacon, options, text, "error")


def _failed(
    beacon: BeaconData, options: MapOptions, message: str, status: str = "failed"
) -> BeaconOutcome:
    """A beacon without a search result: no box, ``status`` ``failed`` or ``error``."""
    budget = options.settings.budget(len(beacon))
    if options.method != "sosbox":
        return EstimateResult(
            id=beacon.id,
            dim=beacon.dim,
            method=options.method,
            n_measurements=len(beacon),
            point=None,
            box=None,
            status=status,
            message=message,
            elapsed=0.0,
            outliers_tolerated=budget,
        )
    return BeaconResult(
        id=beacon.id,
        dim=beacon.dim,
        family=options.model.family(beacon.dim),
        n_measurements=len(beacon),
        outliers_tolerated=budget,
        initial_box=None,
        box=None,
        outliers=None,
        clusters=(),
        leaves=0,
        leaf_kinds={},
        status=status,
        message=message,
        stop_reason="none",
        stats={},
        elapsed=0.0,
    )
