"""Per-axis resolution (``min_width``), splits that respect it, and projected results.

The scale family has unknowns ``(x, y, s)``: a position in metres and a
range scale factor, with ranges ``r_k = |x - p_k| / s_true``, so
``f = s^2 r^2 - |x - p|^2 = 0`` (quadratic and separable in ``(x, y, s)``).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy
from numpy.typing import NDArray
from suite_support import range_family

import sosbox
from sosbox import ConfigError, QuadraticConstraint, Settings, SplitStrategy
from sosbox.core.box import Box
from sosbox.core.settings import load_toml
from sosbox.engine.resolution import Resolution
from sosbox.engine.result import LEAF_KINDS, ProjectedResult, SearchResult, SearchStats
from sosbox.plugins.hookspecs import hookimpl
from sosbox.plugins.manager import Registry, build_plugin_manager
from sosbox.splitting.strategies import (
    bisect_longest,
    bisect_longest_axes,
    offset_split_axes,
    quad_split_axes,
)

FloatArray = NDArray[np.float64]
RESOLVED, DEAD_END = 0, 1
SCALE_BOX = ([-10.0, -10.0, 0.8], [10.0, 10.0, 1.2])
MIN_SIZE, S_WIDTH = 1e-2, 1e-2
SCALE_SETTINGS: dict[str, Any] = {"min_size": MIN_SIZE, "min_width": [None, None, S_WIDTH]}


def scale_family() -> QuadraticConstraint:
    x, y, s, px, py, r = sympy.symbols("x y s px py r")
    expr = s**2 * r**2 - (x - px) ** 2 - (y - py) ** 2
    return QuadraticConstraint("test-scaled-range2d", (x, y, s), (px, py, r), expr, kind="eq")


SCALE = scale_family()


def scale_theta(truth: tuple[float, float], s_true: float, seed: int = 3) -> FloatArray:
    rng = np.random.default_rng(seed)
    robots = np.asarray(truth) + rng.uniform(-15.0, 15.0, (12, 2))
    return np.column_stack([robots, np.linalg.norm(robots - truth, axis=1) / s_true])


#: (truth, s_true): off every cut, at a quad corner with s on the first cut, elsewhere.
TRUTHS = [((1.3, -2.1), 1.07), ((0.0, 0.0), 1.0), ((2.5, -5.0), 0.9)]


def widths(result: SearchResult, kind: int = RESOLVED) -> FloatArray:
    w: FloatArray = (result.leaves_hi - result.leaves_lo)[result.leaf_kinds == kind]
    return w


# --- default behaviour is unchanged ------------------------------------------------


def _robots(seed: int, truth: FloatArray, count: int) -> FloatArray:
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(count, truth.size))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return truth + d * rng.uniform(2.0, 20.0, (count, 1))


def _theta(seed: int, truth: list[float], count: int, shift: int = 0) -> FloatArray:
    robots = _robots(seed, np.asarray(truth, float), count)
    r = np.linalg.norm(robots - np.asarray(truth), axis=1)
    r[:shift] += 2.5
    return np.column_stack([robots, r])


#: Searches whose results the code before ``min_width`` gave; digests of their
#: ``to_dict()`` (without ``elapsed``, the newer settings and the two counters
#: the fused separable test changed), recorded from that code: with the counters,
#: the unfused pipeline still gives the digests recorded before it existed.
GOLDEN: dict[str, tuple[int, FloatArray, tuple[list[float], list[float]], dict[str, Any], str]] = {
    "quad-2d": (
        2, _theta(1, [1.3, -2.2], 10), ([-10, -10], [10, 10]), {"min_size": 1e-3},
        "715c0940f25097f9",
    ),
    "bisect-3d": (
        3, _theta(2, [0.7, 1.1, -0.4], 12), ([-10, -8, -6], [10, 8, 6]),
        {"min_size": 1e-2, "split": "bisect-longest"}, "e46ca022d9f6d0be",
    ),
    "corner-3d": (
        3, _theta(3, [0.0, 5.0, -5.0], 12), ([-10, -10, -10], [10, 10, 10]), {"min_size": 1e-3},
        "91ec185ecac5f871",
    ),
    "outliers-2d": (
        2, _theta(4, [2.0, 3.0], 20, shift=3), ([-10, -10], [10, 10]),
        {"min_size": 1e-3, "outlier_fraction": 0.15, "split": "offset"}, "a1c23043c95d6ce0",
    ),
}  # fmt: skip


def _comparable(result: SearchResult) -> dict[str, Any]:
    d: dict[str, Any] = json.loads(result.to_json())
    d.pop("elapsed")
    d["settings"].pop("min_width")
    d["settings"].pop("inner_boxes")
    # The fused separable test evaluates the closed form for every pair instead
    # of sample signs first: only how the tests split between these two changed.
    d["stats"].pop("decided_by_samples")
    d["stats"].pop("solves")
    for cluster in [d["best"], *d["clusters"]]:  # a key added later
        if cluster is not None:
            cluster.pop("kind")
    return d


def _digest(result: SearchResult) -> str:
    text = json.dumps(_comparable(result), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_the_uniform_paving_gives_the_results_of_before(name: str) -> None:
    dim, theta, box, overrides, digest = GOLDEN[name]
    uniform = {**overrides, "inner_boxes": False}
    result = sosbox.search(range_family(dim), theta, box, **uniform)
    assert result.settings["min_width"] is None
    assert _digest(result) == digest
    # No limit on any axis is the default, through the per-axis code path too.
    explicit = sosbox.search(range_family(dim), theta, box, min_width=[None] * dim, **uniform)
    assert explicit.settings["min_width"] == [None] * dim
    assert _comparable(explicit) == _comparable(result)


#: Bounded-error searches (inequalities, so boxes can be proven inside): seed, shifted
#: ranges (outliers), split, min size, outlier fraction.
INNER_CASES = {
    "quad": (5, 0, "quad", 1e-3, 0.0),
    "outliers-offset": (6, 3, "offset", 1e-3, 0.3),
    "bisect-fine": (7, 1, "bisect-longest", 1e-4, 0.1),
}


@pytest.mark.parametrize("name", sorted(INNER_CASES))
def test_inner_boxes_keep_the_union_of_the_uniform_paving(
    name: str, bounded_range2d: sosbox.ConstraintFamily
) -> None:
    """Inside leaves stand for exactly the resolved leaves they would have been split into."""
    seed, shift, split, min_size, fraction = INNER_CASES[name]
    plain = _theta(seed, [1.3, -2.2], 12, shift)
    theta = np.column_stack([plain, np.full(len(plain), 0.5)])
    settings = {"split": split, "min_size": min_size, "outlier_fraction": fraction}
    box = ([-10, -10], [10, 10])
    uniform = sosbox.search(bounded_range2d, theta, box, **settings, inner_boxes=False)
    inner = sosbox.search(bounded_range2d, theta, box, **settings)
    inside = inner.leaf_kinds == LEAF_KINDS.index("inside")
    assert inside.any() and inner.n_leaves < uniform.n_leaves
    assert inner.stats.boxes_evaluated < uniform.stats.boxes_evaluated
    assert not np.any(uniform.leaf_kinds == LEAF_KINDS.index("inside"))
    # Same union: equal total area, and each paving's leaf centres lie in the other.
    assert inner.leaf_sizes.sum() == pytest.approx(uniform.leaf_sizes.sum(), rel=1e-12)
    for a, b in ((inner, uniform), (uniform, inner)):
        centres = (a.leaves_lo + a.leaves_hi) / 2
        assert all(b.contains(c) for c in centres)
    # An inside leaf is above the resolution.
    assert np.all(inner.leaf_sizes[inside] > min_size)
    # Same clusters' hulls; a cluster's fewest certified outliers can only drop.
    assert [(c.lo, c.hi) for c in inner.clusters] == [(c.lo, c.hi) for c in uniform.clusters]
    for c_inner, c_uniform in zip(inner.clusters, uniform.clusters, strict=True):
        assert c_inner.outliers <= c_uniform.outliers
    assert inner.contains([1.3, -2.2]) and uniform.contains([1.3, -2.2])


def test_default_resolution_is_the_min_size_rule() -> None:
    rng = np.random.default_rng(0)
    lo = rng.uniform(-1, 0, (200, 3))
    hi = lo + rng.uniform(0, 0.4, (200, 3))
    resolution = Resolution.of(Settings(min_size=5e-3), 3)
    axes = resolution.splittable(lo, hi)
    small = np.prod(hi - lo, axis=1) <= 5e-3
    assert np.array_equal(axes, np.repeat(~small[:, None], 3, axis=1))
    assert np.array_equal(resolution.scale, np.ones(3))


# --- the rule ------------------------------------------------------------------------


def test_splittable_axes_follow_the_rule() -> None:
    resolution = Resolution.of(Settings(min_size=0.01, min_width=[None, None, 0.01]), 3)
    lo = np.zeros((4, 3))
    hi = np.array(
        [
            [0.2, 0.2, 0.02],  # area 0.04 > 0.01 and s too wide: every axis
            [0.05, 0.1, 0.02],  # area 0.005: only s
            [0.2, 0.2, 0.01],  # s at its width: only x and y
            [0.1, 0.05, 0.005],  # resolved
        ]
    )
    expected = [[True, True, True], [False, False, True], [True, True, False], [False] * 3]
    assert resolution.splittable(lo, hi).tolist() == expected
    assert resolution.sizes(lo, hi) == pytest.approx([0.04, 0.005, 0.04, 0.005])
    assert resolution.scale == pytest.approx([0.1, 0.1, 0.01])
    every = Resolution.of(Settings(min_width=[0.1, 0.5]), 2)  # no size axes: min_size unused
    assert every.splittable(np.zeros((2, 2)), np.array([[0.1, 0.5], [0.2, 0.5]])).tolist() == [
        [False, False],
        [True, False],
    ]


def test_bisect_longest_measures_widths_against_the_resolution() -> None:
    lo, hi = np.zeros((1, 3)), np.array([[4.0, 4.0, 0.4]])
    axes, scale = np.array([True, True, True]), np.array([0.1, 0.1, 0.001])
    c_lo, c_hi = bisect_longest_axes(lo, hi, axes, scale)
    assert c_hi[0, 0].tolist() == [4.0, 4.0, 0.2] and c_lo[0, 1].tolist() == [0.0, 0.0, 0.2]
    # Plain bisect-longest halves the longest side in absolute terms.
    assert bisect_longest(lo, hi)[1][0, 0].tolist() == [2.0, 4.0, 0.4]
    # An axis that is not splittable is never cut, however long.
    c_lo, c_hi = bisect_longest_axes(lo, hi, np.array([False, True, False]), scale)
    assert c_hi[0, 0].tolist() == [4.0, 2.0, 0.4]
    # Ties go to the lowest axis.
    c_lo, c_hi = bisect_longest_axes(lo, np.array([[1.0, 1.0, 0.1]]), axes, np.array([1, 1, 0.1]))
    assert c_hi[0, 0].tolist() == [0.5, 1.0, 0.1]


@pytest.mark.parametrize(("split", "cuts"), [(quad_split_axes, 2), (offset_split_axes, 3)])
def test_grid_splits_cut_only_the_splittable_axes(split: Any, cuts: int) -> None:
    lo, hi = np.array([[0.0, -1.0, 0.8]]), np.array([[2.0, 1.0, 1.2]])
    axes = np.array([True, False, True])
    c_lo, c_hi = split(lo, hi, axes, np.ones(3))
    assert c_lo.shape == (1, cuts**2, 3)
    assert np.all(c_lo[0, :, 1] == -1.0) and np.all(c_hi[0, :, 1] == 1.0)
    assert math.isclose(float(np.prod(c_hi - c_lo, axis=2).sum()), 2.0 * 2.0 * 0.4)
    assert np.array_equal(c_lo.min(axis=1), lo) and np.array_equal(c_hi.max(axis=1), hi)


# --- searches with a scale factor ----------------------------------------------------


@pytest.mark.parametrize("split", ["quad", "bisect-longest", "offset"])
@pytest.mark.parametrize(("truth", "s_true"), TRUTHS)
def test_truth_stays_in_a_resolved_leaf(
    split: str, truth: tuple[float, float], s_true: float
) -> None:
    result = sosbox.search(
        SCALE, scale_theta(truth, s_true), SCALE_BOX, split=split, **SCALE_SETTINGS
    )
    point = np.array([*truth, s_true])
    assert result.complete and result.contains(point)
    hits = np.all((result.leaves_lo <= point) & (point <= result.leaves_hi), axis=1)
    assert np.any(result.leaf_kinds[hits] == RESOLVED)
    # Every resolved leaf obeys the rule: s at its width, the (x, y) area at min_size.
    w = widths(result)
    assert w.size and np.all(w[:, 2] <= S_WIDTH) and np.all(w[:, 0] * w[:, 1] <= MIN_SIZE)


@pytest.mark.parametrize(("split", "shrink"), [("quad", 2), ("bisect-longest", 2), ("offset", 4)])
@pytest.mark.parametrize(("truth", "s_true"), TRUTHS)
def test_leaves_are_no_narrower_than_needed_on_s(
    split: str, shrink: int, truth: tuple[float, float], s_true: float
) -> None:
    """An axis is cut only while above its width: a leaf is at most one cut below it.

    A cut divides a width by at most ``shrink`` (offset: into quarters and a
    half); tightening cuts only the axes on which a cluster's hull is loose.
    """
    theta = scale_theta(truth, s_true)
    result = sosbox.search(SCALE, theta, SCALE_BOX, split=split, **SCALE_SETTINGS)
    s_widths = widths(result)[:, 2]
    assert np.all(s_widths > S_WIDTH / shrink)
    assert np.all(s_widths <= S_WIDTH)
    # With min_size alone (m^2 times a scale width), s ends too narrow or too wide.
    mixed = sosbox.search(SCALE, theta, SCALE_BOX, split=split, min_size=MIN_SIZE * S_WIDTH)
    mixed_s = widths(mixed)[:, 2]
    assert not np.all((mixed_s > S_WIDTH / shrink) & (mixed_s <= S_WIDTH))


def test_tightening_cuts_only_the_loose_axes() -> None:
    # The truth on a corner of the quad cuts: 4 (x, y) leaves around it, s on a cut too.
    result = sosbox.search(SCALE, scale_theta((0.0, 0.0), 1.0), SCALE_BOX, **SCALE_SETTINGS)
    assert result.stats.tightened > 0
    w = widths(result)
    # The cluster's s extent (two leaves) is within 2 * S_WIDTH: s was not cut again.
    assert np.all(w[:, 2] > S_WIDTH / 2)
    assert np.all(w[:, 0] * w[:, 1] <= MIN_SIZE / 4)
    best = result.best
    assert best is not None
    hull = np.subtract(best.hi, best.lo)
    assert hull[0] * hull[1] <= 2 * MIN_SIZE and hull[2] <= 2 * S_WIDTH


def _registry(*strategies: SplitStrategy) -> Registry:
    class Hooks:
        @hookimpl
        def sosbox_split_strategies(self) -> list[SplitStrategy]:
            return list(strategies)

    return Registry(build_plugin_manager(load_entry_points=False, extra=[Hooks()]))


def test_strategies_that_ignore_the_resolution_still_work() -> None:
    same = SplitStrategy("same", lambda lo, hi: (lo[:, None], hi[:, None]))
    plain = SplitStrategy("plain-bisect", bisect_longest)
    registry = _registry(same, plain)
    truth, s_true = TRUTHS[0]
    theta, point = scale_theta(truth, s_true), [*truth, s_true]
    # Bisecting the longest side in metres: s is cut once x and y are narrow enough.
    result = sosbox.search(
        SCALE, theta, SCALE_BOX, split="plain-bisect", registry=registry, **SCALE_SETTINGS
    )
    assert result.complete and result.contains(point)
    w = widths(result)
    assert w.size and np.all(w[:, 2] <= S_WIDTH) and np.all(w[:, 0] * w[:, 1] <= MIN_SIZE)
    # A split that gives the box back cannot divide it: the box is resolved as it is.
    stuck = sosbox.search(
        SCALE, theta, SCALE_BOX, split="same", fallback_split="same", registry=registry
    )
    assert stuck.complete and stuck.n_leaves == 1 and stuck.leaf_kinds.tolist() == [RESOLVED]
    assert stuck.contains(point)


def test_min_width_validation() -> None:
    for bad, message in [
        ("0.1", "min_width must be a list"),
        (0.1, "min_width must be a list"),
        ([], "empty list"),
        ([0.1, 0.0], r"min_width\[1\] must be > 0"),
        ([-1.0], r"min_width\[0\] must be > 0"),
        ([float("nan")], r"min_width\[0\] must be a finite number"),
        ([math.inf], r"min_width\[0\] must be a finite number"),
        ([True], r"min_width\[0\] must be a finite number"),
        (["wide"], r"min_width\[0\] must be a finite number"),
    ]:
        with pytest.raises(ConfigError, match=message):
            Settings(min_width=bad)
    assert Settings(min_width=("none", None, 1)).min_width == (None, None, 1.0)
    theta = scale_theta(*TRUTHS[0])
    with pytest.raises(ConfigError, match=r"min_width has 2 entries, family .* has 3 unknowns"):
        sosbox.search(SCALE, theta, SCALE_BOX, min_width=[None, 0.1])


def test_min_width_in_a_config_file(tmp_path: Path) -> None:
    path = tmp_path / "sosbox.toml"
    path.write_text('min_size = 0.01\nmin_width = ["none", "none", 0.01]\n', encoding="utf-8")
    search, _ = load_toml(path)
    settings = Settings.from_mapping(search, source=str(path))
    assert settings.min_width == (None, None, 0.01)
    assert settings.to_dict()["min_width"] == [None, None, 0.01]
    assert Settings.from_mapping(json.loads(json.dumps(settings.to_dict()))) == settings
    path.write_text("min_width = [0.01, -2]\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"sosbox.toml: min_width\[1\] must be > 0"):
        load_toml(path)


# --- projections -------------------------------------------------------------------


@pytest.fixture(scope="module")
def scale_result() -> SearchResult:
    truth, s_true = TRUTHS[0]
    return sosbox.search(SCALE, scale_theta(truth, s_true), SCALE_BOX, **SCALE_SETTINGS)


def test_projection_keeps_the_projected_truth(scale_result: SearchResult) -> None:
    truth, s_true = TRUTHS[0]
    plane = scale_result.project([0, 1])
    assert isinstance(plane, ProjectedResult) and plane.axes == (0, 1) and plane.dim == 2
    assert np.array_equal(plane.leaves_lo, scale_result.leaves_lo[:, :2])
    assert plane.contains(truth) and not plane.contains([9.9, 9.9])
    best, full = plane.best, scale_result.best
    assert best is not None and full is not None
    # Clusters of the plane are unions of the search's clusters (leaves join, never part).
    assert set(full.leaves) <= set(best.leaves)
    for c in scale_result.clusters:
        assert sum(set(c.leaves) <= set(p.leaves) for p in plane.clusters) == 1
    assert sorted(i for p in plane.clusters for i in p.leaves) == list(range(plane.n_leaves))
    members = list(best.leaves)
    assert best.lo == tuple(plane.leaves_lo[members].min(axis=0))
    assert best.hi == tuple(plane.leaves_hi[members].max(axis=0))
    assert best.box.contains(truth)
    assert any(c.box.contains(truth) for c in plane.clusters)
    assert plane.initial_box.lo == (-10.0, -10.0) and plane.initial_box.hi == (10.0, 10.0)
    scale = scale_result.project([2])
    assert scale.contains([s_true]) and any(c.box.contains([s_true]) for c in scale.clusters)


def test_projection_json_and_composition(scale_result: SearchResult) -> None:
    swapped = scale_result.project([2, 0])
    d = json.loads(swapped.to_json())
    assert list(d)[:2] == ["family", "axes"] and d["axes"] == [2, 0]
    assert d["initial_box"] == {"lo": [0.8, -10.0], "hi": [1.2, 10.0]}
    assert all(len(leaf["lo"]) == 2 for leaf in d["leaves"])
    assert d["best"]["lo"] == list(swapped.leaves_lo[list(swapped.clusters[0].leaves)].min(axis=0))
    assert "axes" not in scale_result.to_dict(include_leaves=False)
    # Axes of a projection of a projection are those of the search.
    assert swapped.project([1]).axes == (0,)
    assert np.array_equal(swapped.project([1]).leaves_hi, scale_result.leaves_hi[:, [0]])
    moved = swapped.translated([1.0, 0.0])
    assert isinstance(moved, ProjectedResult) and moved.axes == (2, 0)
    for bad in ([], [0, 0], [3], [-1], "01", [0.5]):
        with pytest.raises(ValueError):
            scale_result.project(bad)  # type: ignore[arg-type]


def _two_leaf_result(gap_x: float) -> SearchResult:
    """A result of two resolved leaves at two scales, ``gap_x`` apart on x."""
    lo = np.array([[0.0, 0.0, 0.90], [1.0 + gap_x, 0.0, 0.95]])
    hi = lo + np.array([1.0, 1.0, 0.01])
    return SearchResult(
        family="two-leaves",
        initial_box=Box((0.0, 0.0, 0.8), (4.0, 4.0, 1.2)),
        n_measurements=5,
        outliers_tolerated=1,
        leaves_lo=lo,
        leaves_hi=hi,
        leaf_outliers=np.array([1, 0]),
        leaf_kinds=np.zeros(2, dtype=np.int8),
        clusters=[],
        stop_reason="exhausted",
        stats=SearchStats(),
        settings={},
        elapsed=0.0,
    )


def test_projection_joins_leaves_apart_only_on_a_dropped_axis() -> None:
    touching = _two_leaf_result(0.0).project([0, 1])
    assert len(touching.clusters) == 1
    best = touching.best
    assert best is not None and best.leaves == (0, 1) and best.outliers == 0
    assert best.lo == (0.0, 0.0) and best.hi == (2.0, 1.0)
    # A gap on a kept axis separates them, unless ``gap`` bridges it.
    apart = _two_leaf_result(0.05)
    assert len(apart.project([0, 1]).clusters) == 2
    assert len(apart.project([0, 1], gap=0.05).clusters) == 1
    assert len(apart.project([0, 1], gap=0.04).clusters) == 2
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="gap"):
            apart.project([0, 1], gap=bad)


def test_surviving_interval_on_one_axis(scale_result: SearchResult) -> None:
    _, s_true = TRUTHS[0]
    interval = scale_result.surviving_interval(2)
    assert interval is not None
    lo, hi = interval
    assert lo <= s_true <= hi and hi - lo <= 2 * S_WIDTH
    alive = scale_result.leaf_kinds != DEAD_END
    assert (
        lo == scale_result.leaves_lo[alive, 2].min()
        and hi == scale_result.leaves_hi[alive, 2].max()
    )
    # Dead ends are left out: here they reach much further on s.
    dead = scale_result.leaf_kinds == DEAD_END
    assert scale_result.leaves_hi[dead, 2].max() - scale_result.leaves_lo[dead, 2].min() > 0.2
    assert scale_result.project([2]).surviving_interval(0) == interval
    with pytest.raises(ValueError, match="out of range"):
        scale_result.surviving_interval(3)


def test_surviving_interval_of_an_empty_paving() -> None:
    theta = np.array([[0.0, 0.0, 1.0], [50.0, 0.0, 1.0]])  # no common point
    result = sosbox.search(SCALE, theta, SCALE_BOX, **SCALE_SETTINGS)
    assert result.surviving_interval(2) is None
