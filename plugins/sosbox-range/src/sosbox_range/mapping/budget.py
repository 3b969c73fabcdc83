"""The data-tuned outlier budget (``--outliers auto[:K]``): a bracket on the fewest outliers.

A first pass bounds the fewest ranges any point of the box violates from
below (``c_lo``, certified); counting the ranges violated at a few points of
its best leaves bounds it from above (``c_hi``, witnessed by a point), the
way Jaulin's GOMNE brackets the minimal outlier number.  The budget is
``c_hi + ceil(K sqrt(c_hi + 1))``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from sosbox.plugin_api import LeafKind, SearchResult, Settings, SosboxError, StopReason, search
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.band import fit_beacon
from sosbox_range.mapping.deadline import Deadline, capped, explosion_hint
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.passes import as_truth, search_pass
from sosbox_range.mapping.point_count import counts_at, has_witness
from sosbox_range.mapping.point_estimate import estimate_in_box
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.mapping.status import BeaconStatus
from sosbox_range.mapping.tighten import search_tightened
from sosbox_range.models.bounds import min_measurements
from sosbox_range.models.range_models import ScaledRange

if TYPE_CHECKING:
    from sosbox.plugin_api import ProgressCallback

__all__ = [
    "AUTO_FIRST_FRACTION",
    "AUTO_K",
    "AUTO_MAX_FRACTION",
    "CANDIDATE_LEAVES",
    "auto_tolerated",
    "first_pass_budgets",
    "fraction_for",
    "search_tuned",
    "tuned_budget",
]


#: The first pass of ``auto_outliers`` tolerates this share of the ranges ...
AUTO_FIRST_FRACTION = 0.1


#: ... doubled while no leaf survives, up to this share.
AUTO_MAX_FRACTION = 0.5


#: ``K`` of ``--outliers auto`` without ``:K``.
AUTO_K = 1.0


#: The first pass's surviving leaves with the lowest certified counts whose
#: centres are counted (the best of them: a ``3^dim`` grid of points each).
CANDIDATE_LEAVES = 512


#: Leaves of the lowest counts whose ``3^dim`` grid points are counted too.
GRID_LEAVES = 8

#: The first pass's leaves are this many times wider than the final pass's (a model
#: with a point witness: :func:`coarser`).
FIRST_PASS_COARSER = 8.0

#: Robust fits start at this many of the best leaves ...
FIT_LEAVES = 8

#: ... each bounded to this many leaf widths around its leaf.
FIT_REACH = 5.0


def auto_tolerated(c: int, k: float) -> int:
    """The tuned budget ``c + ceil(K sqrt(c + 1))``."""
    return c + math.ceil(k * math.sqrt(c + 1))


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
    deadline: Deadline | None = None,
) -> tuple[dict[str, Any], BeaconResult]:
    """The data-tuned outlier budget of ``beacon`` and the first pass that chose it.

    A first search tolerates :data:`AUTO_FIRST_FRACTION` of the ranges,
    doubled while no leaf survives (up to :data:`AUTO_MAX_FRACTION`, at most
    all but ``dim + 1``).  It brackets the fewest ranges ``c*`` that a point
    of the searched box violates (for the best ``s`` of the model's interval):

    * ``c_lo`` (certified): the fewest certified counts over its surviving
      (not dead-end) leaves.  A point in such a leaf violates at least that
      leaf's certified count; a point outside them was pruned with more than
      the pass's budget, which is ``>= c_lo``; so no point violates fewer.
      The pass splits every surviving box down to its ``min_size`` (no inside
      leaves; :func:`coarser` leaves with a point witness), so the counts are
      those of one resolution.
    * ``c_hi`` (witnessed): the fewest ranges violated, counted exactly
      (:func:`~sosbox_range.mapping.point_count.counts_at`), at the centres of
      the :data:`CANDIDATE_LEAVES` leaves of lowest certified count and a
      ``3^dim`` grid in each of the :data:`GRID_LEAVES` lowest, and at robust
      fits started from the :data:`FIT_LEAVES` lowest; ``witness`` holds the
      point, its scale and count.

    The budget is ``c_hi + ceil(K sqrt(c_hi + 1))`` (at most all but
    ``dim + 1`` ranges), ``K = options.auto_outliers``.  The exact model
    (``e = 0``) has no point witness (a point fits a range only on a
    circle): its budget is ``c_lo + ceil(K sqrt(c_lo + 1))`` (``how`` says
    which).  Every entry is None when no leaf survives the last first pass;
    ``tolerated`` is None too when a guard stopped it.  The first pass is
    not clustered: its result keeps only the candidate leaves (``search``),
    with the counts of the whole paving in ``leaves`` and ``leaf_kinds``.
    """
    n, dim = len(beacon), beacon.dim
    k = options.auto_outliers if options.auto_outliers is not None else AUTO_K
    limit = deadline or Deadline(None)
    for count in first_pass_budgets(n, dim):
        # A uniform paving: an inside leaf would be coarse and certify fewer outliers,
        # so c_lo would depend on where the search stopped splitting.
        first_settings = replace(
            settings, outlier_fraction=fraction_for(count, n), inner_boxes=False
        )
        if has_witness(options.model):
            first_settings = coarser(first_settings, dim)
        first = _first_pass(beacon, options, limit.bound(first_settings), progress, run)
        found = first.search
        assert found is not None
        c_lo = _fewest_outliers(found)
        if c_lo is not None or not found.complete or limit.passed:
            break
    assert found is not None
    info: dict[str, Any] = {"c_lo": c_lo, "c_hi": None, "K": k, "tolerated": None}
    info.update(how=None, first_pass=count, witness=None)
    if c_lo is None or not found.complete:
        return info, first
    if has_witness(options.model):
        witness = _witness(beacon, options, found)
        base, info["witness"] = max(witness["count"], c_lo), witness
        info["c_hi"] = witness["count"]
        info["how"] = "c_hi + ceil(K sqrt(c_hi + 1)), c_hi counted at a point"
    else:
        base = c_lo
        info["how"] = "c_lo + ceil(K sqrt(c_lo + 1)): the exact model has no point witness"
    info["tolerated"] = min(auto_tolerated(base, k), _max_tolerated(n, dim))
    return info, first


def coarser(settings: Settings, dim: int) -> Settings:
    """``settings`` with leaves :data:`FIRST_PASS_COARSER` times wider on every axis.

    The first pass of a model with a point witness only has to bring the
    candidate points near the consistent set (the robust fits from the best
    leaves land on it) and to certify ``c_lo``; a coarser paving does both
    for a fraction of the boxes.  The exact model's budget rests on ``c_lo``
    alone and keeps the final resolution.
    """
    widths = settings.min_width
    wider = (
        None
        if widths is None
        else tuple(None if w is None else w * FIRST_PASS_COARSER for w in widths)
    )
    return replace(settings, min_size=settings.min_size * FIRST_PASS_COARSER**dim, min_width=wider)


def _first_pass(
    beacon: BeaconData,
    options: MapOptions,
    settings: Settings,
    progress: ProgressCallback | None,
    run: Callable[..., SearchResult],
) -> BeaconResult:
    """The first pass, reduced to its candidate leaves before anything clusters them."""
    whole: dict[str, SearchResult] = {}

    def reduced(
        family: Any, parameters: Any, box: Any, *, settings: Settings, progress: Any = None
    ) -> SearchResult:
        result = run(family, parameters, box, settings=settings, progress=progress)
        whole["result"] = result
        return _candidates(result)

    searched, was_capped = capped(settings)
    first = search_pass(beacon, options, searched, None, progress, run=reduced)
    result = whole["result"]
    kinds = {kind.label: int(np.sum(result.leaf_kinds == kind)) for kind in LeafKind}
    first = replace(first, leaves=result.n_leaves, leaf_kinds=kinds)
    if result.complete:
        return first
    message = f"the first pass was stopped by the {result.stop_reason} guard"
    if was_capped and result.stop_reason == StopReason.MAX_BOXES:
        message = explosion_hint(options.error_bound, settings.min_size)
    return _stopped(first, message)


def _candidates(result: SearchResult) -> SearchResult:
    """``result`` with only its :data:`CANDIDATE_LEAVES` surviving leaves of lowest count."""
    alive = np.flatnonzero(result.leaf_kinds != LeafKind.DEAD_END)
    if alive.size == 0:  # dead ends only: the status needs them, and nothing explodes
        return result
    keep = alive[np.argsort(result.leaf_outliers[alive], kind="stable")[:CANDIDATE_LEAVES]]
    keep.sort()
    part = replace(
        result,
        leaves_lo=result.leaves_lo[keep],
        leaves_hi=result.leaves_hi[keep],
        leaf_outliers=result.leaf_outliers[keep],
        leaf_kinds=result.leaf_kinds[keep],
        clusters=[],
    )
    return SearchResult.merge([part])


def _witness(beacon: BeaconData, options: MapOptions, first: SearchResult) -> dict[str, Any]:
    """The point of the candidates that violates the fewest ranges: ``x``, ``s``, ``count``."""
    dim = beacon.dim
    alive = np.flatnonzero(first.leaf_kinds != LeafKind.DEAD_END)
    order = alive[np.argsort(first.leaf_outliers[alive], kind="stable")]
    lo, hi = first.leaves_lo[order, :dim], first.leaves_hi[order, :dim]
    steps = np.stack(np.meshgrid(*([np.linspace(0.0, 1.0, 3)] * dim), indexing="ij"), axis=-1)
    steps = steps.reshape(-1, dim)
    best = slice(0, GRID_LEAVES)
    grid = lo[best, None, :] + steps[None, :, :] * (hi[best] - lo[best])[:, None, :]
    points = np.concatenate(
        [
            (lo + hi) / 2,
            grid.reshape(-1, dim),
            _fitted(beacon, options, lo, hi),
            _own_fit(beacon, options, first),
        ]
    )
    counted = counts_at(points, beacon.positions, beacon.ranges, options.model)
    at = int(np.argmin(counted.counts))
    s = float(counted.scales[at])
    return {
        "x": [float(v) for v in points[at]],
        "s": None if np.isnan(s) else s,
        "count": int(counted.counts[at]),
        "points": int(points.shape[0]),
    }


def _fitted(beacon: BeaconData, options: MapOptions, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Robust fits near the :data:`FIT_LEAVES` best leaves: points a narrow band needs.

    A leaf centre is within a leaf width of the consistent set, which a band
    much narrower than the leaf (noise-free ranges) misses; a robust fit of
    ``(x, s)`` bounded to :data:`FIT_REACH` leaf widths around the leaf lands
    on it.
    """
    model = options.model
    interval = model.scale_interval if isinstance(model, ScaledRange) else None
    e = model.error_bound
    out = []
    for k in range(min(FIT_LEAVES, lo.shape[0])):
        half = FIT_REACH * (hi[k] - lo[k]) / 2
        centre = (lo[k] + hi[k]) / 2
        fit = estimate_in_box(beacon, centre - half, centre + half, e, interval)
        out.append(fit.point)
    return np.asarray(out, dtype=np.float64).reshape(-1, beacon.dim)


def _own_fit(beacon: BeaconData, options: MapOptions, first: SearchResult) -> np.ndarray:
    """The beacon's own robust fit over the whole box (:func:`fit_beacon`), if it lies in the box.

    With a band at the range resolution (noise-free ranges) the fits near
    coarse leaves can stall short of the consistent set; the global fit,
    which the data-chosen band comes from, lands on it.
    """
    model = options.model
    interval = model.scale_interval if isinstance(model, ScaledRange) else None
    try:
        point = np.asarray(fit_beacon(beacon, interval).x, dtype=np.float64)
    except SosboxError:
        return np.empty((0, beacon.dim))
    box = first.initial_box
    lo, hi = (np.asarray(c, dtype=np.float64)[: beacon.dim] for c in (box.lo, box.hi))
    inside = bool(np.all((lo <= point) & (point <= hi)))
    return point.reshape(1, -1) if inside else np.empty((0, beacon.dim))


def _stopped(result: BeaconResult, message: str) -> BeaconResult:
    """``result`` as an unfinished beacon: no box, ``message`` says why."""
    return replace(
        result,
        box=None,
        outliers=None,
        clusters=(),
        extras={},
        cluster_kinds=(),
        status=BeaconStatus.UNFINISHED,
        message=message,
    )


def _fewest_outliers(result: SearchResult) -> int | None:
    """The fewest certified outliers over the surviving (not dead-end) leaves."""
    alive = result.leaf_kinds != LeafKind.DEAD_END
    return int(result.leaf_outliers[alive].min()) if alive.any() else None


def search_tuned(
    beacon: BeaconData,
    options: MapOptions,
    settings: Settings,
    truth: Sequence[float] | None,
    progress: ProgressCallback | None = None,
    run: Callable[..., SearchResult] = search,
    tighten: bool = True,
) -> BeaconResult:
    """The beacon with the budget of :func:`tuned_budget`, then the final tightening.

    ``settings.time_budget`` bounds the whole beacon: the first passes, the
    final pass and the tightening (:func:`~sosbox_range.mapping.tighten.search_tightened`,
    skipped when ``tighten`` is false) share one deadline, each getting the
    time left.  A first pass that finds no leaf is the result (``empty``);
    one stopped by a guard, or a deadline passed before the final pass, gives
    an ``unfinished`` beacon without a box.
    """
    deadline = Deadline.start(settings)
    info, first = tuned_budget(beacon, options, settings, progress, run, deadline)
    if info["tolerated"] is None and first.status != BeaconStatus.UNFINISHED:
        return replace(first, truth=as_truth(truth), budget=info)
    if first.status == BeaconStatus.UNFINISHED:
        return replace(first, truth=as_truth(truth), budget=info)
    if deadline.passed:
        stopped = _stopped(first, "the time budget ran out after the first pass")
        return replace(
            stopped, truth=as_truth(truth), budget=info, stop_reason=StopReason.TIME_BUDGET
        )
    fraction = fraction_for(info["tolerated"], len(beacon))
    final_settings, was_capped = capped(replace(settings, outlier_fraction=fraction))
    final_settings = deadline.bound(final_settings)
    if tighten:
        final = search_tightened(beacon, options, final_settings, truth, progress, run, deadline)
    else:
        final = search_pass(beacon, options, final_settings, truth, progress, run)
    if was_capped and final.stop_reason == StopReason.MAX_BOXES:
        final = replace(final, message=explosion_hint(options.error_bound, settings.min_size))
    return replace(final, budget=_raised_floor(info, final), elapsed=first.elapsed + final.elapsed)


def _raised_floor(info: dict[str, Any], final: BeaconResult) -> dict[str, Any]:
    """``info`` with ``c_lo`` raised to the final paving's fewest certified count.

    Sound for the same reason as the first pass's: a point outside the final
    surviving leaves violates more than ``tolerated``, which is at least the
    count of every surviving leaf; the final (finer) leaves certify more.
    """
    fewest = None if final.search is None else _fewest_outliers(final.search)
    if fewest is None or info["c_lo"] is None or fewest <= info["c_lo"]:
        return info
    return {**info, "c_lo": fewest}
