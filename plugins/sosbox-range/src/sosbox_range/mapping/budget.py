"""The data-tuned outlier budget (``--outliers auto[:K]``)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from sosbox.plugin_api import LeafKind, SearchResult, Settings, SosboxError, search
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.passes import as_truth, search_pass
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.models.bounds import min_measurements

if TYPE_CHECKING:
    from sosbox.plugin_api import ProgressCallback

__all__ = [
    "AUTO_FIRST_FRACTION",
    "AUTO_K",
    "AUTO_MAX_FRACTION",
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
        first = search_pass(beacon, options, first_settings, None, progress, run)
        assert first.search is not None
        c_min = _fewest_outliers(first.search)
        if c_min is not None:
            break
    tolerated = None if c_min is None else min(auto_tolerated(c_min, k), _max_tolerated(n, dim))
    info = {"c_min": c_min, "K": k, "tolerated": tolerated, "first_pass": count}
    return info, first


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
) -> BeaconResult:
    """:func:`search_pass` with the budget of :func:`tuned_budget` (the first pass if empty)."""
    info, first = tuned_budget(beacon, options, settings, progress, run)
    if info["tolerated"] is None:
        return replace(first, truth=as_truth(truth), budget=info)
    fraction = fraction_for(info["tolerated"], len(beacon))
    final = search_pass(
        beacon, options, replace(settings, outlier_fraction=fraction), truth, progress, run
    )
    return replace(final, budget=info, elapsed=first.elapsed + final.elapsed)
