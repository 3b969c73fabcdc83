"""Engine: soundness on noise-free and outlier-laden data, fallback, guards, results."""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np
import pytest
import sympy
from core_helpers import distance_bounds, range_parameters, ranges
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from suite_support import range_family

import sosbox
from sosbox import Box, ConfigError, ConstraintFamily, Settings
from sosbox.engine.result import LEAF_KINDS, STOP_REASONS, SearchResult

FloatArray = NDArray[np.float64]
RESOLVED, DEAD_END, UNFINISHED = range(3)


def _tol(box: Box) -> float:
    return 1e-9 * float(np.max(np.subtract(box.hi, box.lo)))


def _surrounding_robots(
    rng: np.random.Generator, truth: FloatArray, count: int, near: float, far: float
) -> FloatArray:
    direction = rng.normal(size=(count, truth.size))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return truth + direction * rng.uniform(near, far, (count, 1))


def _leaves_containing(result: SearchResult, point: FloatArray, tol: float) -> NDArray[np.int64]:
    inside = np.all((result.leaves_lo - tol <= point) & (point <= result.leaves_hi + tol), axis=1)
    return np.flatnonzero(inside)


def _check_clusters(result: SearchResult) -> None:
    """Clusters partition the leaves, and each hull is its leaves' hull."""
    seen: list[int] = []
    for cluster in result.clusters:
        members = np.asarray(cluster.leaves)
        assert cluster.support == members.size > 0
        assert np.array_equal(result.leaves_lo[members].min(axis=0), cluster.lo)
        assert np.array_equal(result.leaves_hi[members].max(axis=0), cluster.hi)
        assert cluster.outliers == int(result.leaf_outliers[members].min())
        seen.extend(cluster.leaves)
    assert sorted(seen) == list(range(result.n_leaves))


@st.composite
def noise_free_scenario(draw: st.DrawFn) -> dict[str, Any]:
    dim = draw(st.sampled_from([2, 3]))
    coord = st.floats(-20.0, 20.0, allow_nan=False)
    truth = np.array([draw(coord) for _ in range(dim)])
    # Initial boxes of aspect ratio <= 1 : 10; the truth inside, sometimes on a face.
    scale = draw(st.floats(0.5, 30.0))
    margin = st.one_of(st.just(0.0), st.floats(0.1, 1.0)).map(lambda v: v * scale)
    lo = truth - np.array([draw(margin) for _ in range(dim)])
    hi = truth + np.array([draw(margin) for _ in range(dim)])
    assume(np.all(hi - lo >= 0.1 * scale))
    count = draw(st.integers(dim + 2, 12))
    seed = draw(st.integers(0, 2**32 - 1))
    robots = _surrounding_robots(np.random.default_rng(seed), truth, count, 1.0, 40.0)
    # Robots in general position: the noise-free answer is the one point.
    directions = robots - truth
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    assume(np.linalg.svd(directions, compute_uv=False).min() > 0.3 * math.sqrt(count / dim))
    box = Box.from_bounds(lo, hi)
    # Leaves 10^1.5 to 10^3 (2D) or 10^1 to 10^2 (3D) times narrower than the initial box.
    shrink = draw(st.floats(1.5, 3.0) if dim == 2 else st.floats(1.0, 2.0))
    return {
        "truth": truth,
        "robots": robots,
        "box": box,
        "min_size": box.size * 10 ** (-shrink * dim),
    }


@settings(
    max_examples=40,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(noise_free_scenario())
def test_noise_free_truth_is_never_pruned(scenario: dict[str, Any]) -> None:
    truth, robots, box = scenario["truth"], scenario["robots"], scenario["box"]
    dim = truth.size
    theta = range_parameters(robots, ranges(truth, robots))
    result = sosbox.search(range_family(dim), theta, box, min_size=scenario["min_size"])
    tol = _tol(box)
    assert result.complete and result.stop_reason == "exhausted"
    assert result.outliers_tolerated == 0
    assert result.contains(truth, tol), "the true point was pruned"
    hits = _leaves_containing(result, truth, tol)
    assert np.any(result.leaf_kinds[hits] == RESOLVED), "no resolved leaf holds the truth"
    best = result.best
    assert best is not None
    assert np.any(result.leaf_kinds[list(best.leaves)] == RESOLVED)
    # The truth's cluster ranks with the best: resolved, no certified outliers.
    # (With few ranges a second zero-outlier cluster near a mirror point or a
    # tangency can outrank it on support, so "best contains the truth" is not
    # a property of the search.)
    truth_clusters = [c for c in result.clusters if c.box.contains(truth.tolist(), tol)]
    assert any(
        c.outliers == best.outliers == 0 and np.any(result.leaf_kinds[list(c.leaves)] == RESOLVED)
        for c in truth_clusters
    )
    assert np.all(result.leaf_sizes[result.leaf_kinds == RESOLVED] <= scenario["min_size"])
    _check_clusters(result)
    # One constraint per measurement: every test is decided by samples or by a solve.
    stats = result.stats
    assert stats.tests == stats.decided_by_samples + stats.solves
    assert stats.certificates + stats.certificates_rejected <= stats.solves
    # The closed form never fails a solve; a rejected certificate (at an exact tie) is undecided.
    assert stats.undecided == stats.certificates_rejected


def _gross_outliers(
    seed: int, dim: int, count: int, k: int
) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    rng = np.random.default_rng(seed)
    truth = rng.uniform(-10.0, 10.0, dim)
    robots = _surrounding_robots(rng, truth, count, 3.0, 30.0)
    r = ranges(truth, robots)
    bad = rng.choice(count, k, replace=False)
    r[bad] += rng.choice([-1.0, 1.0], k) * rng.uniform(2.0, 3.0, k)
    return truth, range_parameters(robots, np.abs(r)), bad


@pytest.mark.parametrize(("dim", "seed"), [(2, 1), (2, 2), (3, 3)])
def test_gross_outliers_within_budget_keep_the_truth(dim: int, seed: int) -> None:
    count, k = 20, 3
    truth, theta, _ = _gross_outliers(seed, dim, count, k)
    box = Box.from_bounds([-16.0] * dim, [16.0] * dim)
    min_size = 1e-2 ** (dim / 2) * 0.5
    result = sosbox.search(range_family(dim), theta, box, outlier_fraction=0.15, min_size=min_size)
    assert result.outliers_tolerated == 3 and result.complete
    tol = _tol(box)
    assert result.contains(truth, tol)
    hits = _leaves_containing(result, truth, tol)
    assert np.any(result.leaf_kinds[hits] == RESOLVED)
    # The truth's leaf carries exactly the k injected outliers (and no inlier).
    assert k in set(result.leaf_outliers[hits].tolist())
    best = result.best
    assert best is not None and best.box.contains(truth.tolist(), tol) and best.outliers == k
    # Without the budget, no small box can hold the truth: the outliers miss it by >= 2 m.
    strict = sosbox.search(range_family(dim), theta, box, min_size=min_size)
    hits = _leaves_containing(strict, truth, tol)
    assert not np.any(strict.leaf_kinds[hits] == RESOLVED)


def _bounded_problem(
    count: int = 30, bound: float = 0.3, seed: int = 42
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    rng = np.random.default_rng(seed)
    truth = np.array([2.5, -1.25])
    robots = _surrounding_robots(rng, truth, count, 5.0, 30.0)
    noisy = ranges(truth, robots) + rng.uniform(-bound, bound, count)
    theta = np.column_stack([robots, noisy, np.full(count, bound)])
    return truth, robots, noisy, theta


def test_bounded_error_inequalities_keep_the_truth(bounded_range2d: ConstraintFamily) -> None:
    """``|x - p| in [r - e, r + e]`` as two ``ge`` constraints, noise uniform in [-e, e]."""
    bound = 0.3
    truth, robots, noisy, theta = _bounded_problem(bound=bound)
    box = Box.from_bounds([-20.0, -20.0], [20.0, 20.0])
    result = sosbox.search(bounded_range2d, theta, box, min_size=1e-3)
    assert result.complete and result.contains(truth, _tol(box))
    best = result.best
    assert best is not None and best.box.contains(truth.tolist())
    # Every resolved leaf is consistent with the geometry of all 30 intervals.
    resolved = result.leaf_kinds == RESOLVED
    assert resolved.sum() > 10
    for lo, hi in zip(result.leaves_lo[resolved], result.leaves_hi[resolved], strict=True):
        d_min, d_max = distance_bounds(robots, lo, hi)
        assert np.all((d_min <= noisy + bound) & (d_max >= noisy - bound))
    # The intervals do localise the truth.
    assert best.size < 1.0


def _offset_scenario(seed: int = 2) -> tuple[FloatArray, FloatArray]:
    rng = np.random.default_rng(seed)
    truth = np.array([0.0, 3.1])  # on the first quad cut x = 0 of [-8, 8]^2
    robots = _surrounding_robots(rng, truth, 40, 5.0, 30.0)
    noisy = ranges(truth, robots) + rng.normal(0.0, 0.01, 40)
    return truth, range_parameters(robots, noisy)


def test_offset_fallback_rescues_a_point_on_a_cut_line(range2d: sosbox.QuadraticConstraint) -> None:
    truth, theta = _offset_scenario()
    box = Box.from_bounds([-8.0, -8.0], [8.0, 8.0])
    with_fallback = sosbox.search(range2d, theta, box, min_size=1e-3)
    assert with_fallback.settings["fallback_split"] == "offset"
    assert with_fallback.stats.fallback_splits > 0
    assert with_fallback.contains(truth)
    best = with_fallback.best
    assert best is not None and best.box.contains(truth.tolist())
    # Noisy ranges, no outliers tolerated: the search ends in dead ends, not resolved boxes.
    assert np.all(with_fallback.leaf_kinds == DEAD_END)
    without = sosbox.search(range2d, theta, box, min_size=1e-3, fallback_split="none")
    assert without.settings["fallback_split"] is None
    assert without.stats.fallback_splits == 0
    worst = without.best
    assert worst is not None and worst.box.contains(truth.tolist())
    # The first pass alone stops at a box straddling x = 0 many times larger.
    assert worst.size >= 16 * best.size


def _wide_problem() -> tuple[FloatArray, FloatArray]:
    """A +-0.5 m band around 50 ranges: a region of many boxes survives every level."""
    truth, _, _, theta = _bounded_problem(count=50, bound=0.5, seed=9)
    return truth, theta


def test_max_boxes_guard_stops_and_keeps_the_truth(bounded_range2d: ConstraintFamily) -> None:
    truth, theta = _wide_problem()
    box = Box.from_bounds([-16.0, -16.0], [16.0, 16.0])
    result = sosbox.search(bounded_range2d, theta, box, min_size=1e-8, max_boxes=3000)
    assert result.stop_reason == "max_boxes" and not result.complete
    assert result.stats.boxes_evaluated <= 3000
    assert np.any(result.leaf_kinds == UNFINISHED)
    assert result.contains(truth, _tol(box))
    assert json.loads(result.to_json(include_leaves=False))["stop_reason"] == "max_boxes"


def test_max_boxes_guard_on_the_first_split(bounded_range2d: ConstraintFamily) -> None:
    truth, theta = _wide_problem()
    box = Box.from_bounds([-16.0, -16.0], [16.0, 16.0])
    result = sosbox.search(bounded_range2d, theta, box, max_boxes=1)
    assert result.stop_reason == "max_boxes"
    assert result.n_leaves == 1 and result.leaf_kinds[0] == UNFINISHED
    assert np.array_equal(result.leaves_lo[0], box.lo) and result.contains(truth)


def test_time_budget_guard_stops_and_keeps_the_truth(bounded_range2d: ConstraintFamily) -> None:
    truth, theta = _wide_problem()
    box = Box.from_bounds([-16.0, -16.0], [16.0, 16.0])
    budget = 1.0
    started = time.perf_counter()
    result = sosbox.search(
        bounded_range2d,
        theta,
        box,
        min_size=1e-8,
        time_budget=budget,
        max_boxes=10**9,
        inner_boxes=False,  # with inner boxes this search ends within the budget
    )
    wall = time.perf_counter() - started
    assert result.stop_reason == "time_budget" and not result.complete
    assert np.any(result.leaf_kinds == UNFINISHED)
    assert result.contains(truth, _tol(box))
    # The guard bounds what the caller waits for: it catches a search that ignores
    # it, not a slow one.  Clustering the ~8e5 unfinished leaves takes 2-3 s on an
    # idle 2-core machine and several times that on a loaded one, hence the slack.
    assert result.elapsed <= wall
    assert wall < budget + 60.0, f"search() returned after {wall:.1f} s with time_budget={budget}"


def test_time_budget_spent_on_the_root_box_keeps_the_root(
    bounded_range2d: ConstraintFamily,
) -> None:
    """A budget that runs out while the root box is evaluated must not prune everything."""
    truth, _, _, theta = _bounded_problem(count=3000, bound=0.5, seed=5)
    box = Box.from_bounds([-16.0, -16.0], [16.0, 16.0])
    result = sosbox.search(bounded_range2d, theta, box, time_budget=1e-9)
    assert result.stop_reason == "time_budget"
    assert result.contains(truth), f"no leaf holds the truth ({result.n_leaves} leaves)"
    assert np.all(result.leaf_kinds == UNFINISHED)


def test_settings_round_trip_into_the_result(range2d: sosbox.QuadraticConstraint) -> None:
    truth = np.array([1.0, 2.0])
    robots = _surrounding_robots(np.random.default_rng(1), truth, 10, 2.0, 10.0)
    theta = range_parameters(robots, ranges(truth, robots))
    chosen: dict[str, Any] = {
        "backend": "separable",
        "backend_options": {},
        "split": "bisect-longest",
        "fallback_split": "quad",
        "outlier_fraction": 0.1,
        "min_size": 0.05,
        "min_width": [None, 0.5],
        "verify": "exact",
        "max_boxes": 123_456,
        "time_budget": 60.0,
        "on_backend_error": "undecided",
        "record_explored": True,
        "inner_boxes": False,
    }
    assert set(chosen) == set(Settings().to_dict())
    result = sosbox.search(range2d, theta, ([-5, -5], [5, 5]), **chosen)
    assert result.settings == chosen
    assert Settings.from_mapping(result.settings) == Settings(**chosen)
    assert result.outliers_tolerated == 1
    assert len(result.explored) == result.stats.levels > 0
    assert result.contains(truth)
    # Base settings plus overrides: overrides win, the rest comes from the base.
    base = Settings(split="offset", min_size=0.5, max_boxes=999)
    again = sosbox.search(range2d, theta, ([-5, -5], [5, 5]), settings=base, min_size=0.25)
    assert again.settings["split"] == "offset" and again.settings["max_boxes"] == 999
    assert again.settings["min_size"] == 0.25


def test_exact_and_margin_verification_give_the_same_paving(
    range3d: sosbox.QuadraticConstraint,
) -> None:
    truth = np.array([0.3, -0.7, 1.1])
    robots = _surrounding_robots(np.random.default_rng(4), truth, 8, 2.0, 10.0)
    theta = range_parameters(robots, ranges(truth, robots))
    box = ([-4, -4, -4], [4, 4, 4])
    margin = sosbox.search(range3d, theta, box, min_size=1e-3)
    exact = sosbox.search(range3d, theta, box, min_size=1e-3, verify="exact")
    assert exact.settings["verify"] == "exact"
    assert np.array_equal(margin.leaves_lo, exact.leaves_lo)
    assert np.array_equal(margin.leaves_hi, exact.leaves_hi)
    assert exact.stats.certificates == margin.stats.certificates > 0


def test_result_json_is_valid(range2d: sosbox.QuadraticConstraint) -> None:
    _, theta = _offset_scenario()
    result = sosbox.search(range2d, theta, ([-8, -8], [8, 8]), min_size=1e-3)

    def refuse(constant: str) -> None:
        raise ValueError(f"non-standard JSON constant {constant}")

    data = json.loads(result.to_json(), parse_constant=refuse)
    assert data["stop_reason"] in STOP_REASONS and data["stop_reason"] == result.stop_reason
    assert data["n_leaves"] == result.n_leaves == len(data["leaves"])
    assert data["family"] == range2d.name and data["n_measurements"] == 40
    assert data["initial_box"] == {"lo": [-8.0, -8.0], "hi": [8.0, 8.0]}
    assert data["settings"] == result.settings
    assert data["stats"]["tests"] == result.stats.tests
    assert {leaf["kind"] for leaf in data["leaves"]} <= set(LEAF_KINDS)
    best = result.best
    assert best is not None and data["best"] == data["clusters"][0]
    assert data["best"]["lo"] == list(best.lo) and data["best"]["support"] == best.support
    assert math.isclose(data["best"]["size"], best.size)
    slim = json.loads(result.to_json(include_leaves=False), parse_constant=refuse)
    assert "leaves" not in slim and slim["n_leaves"] == result.n_leaves


def test_engine_input_errors(range2d: sosbox.QuadraticConstraint) -> None:
    theta = np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]])
    with pytest.raises(ConfigError, match="axes"):
        sosbox.search(range2d, theta, ([0, 0, 0], [1, 1, 1]))
    with pytest.raises(ConfigError, match="shape"):
        sosbox.search(range2d, theta[:, :2], ([0, 0], [1, 1]))
    with pytest.raises(ConfigError, match="inverted"):
        sosbox.search(range2d, theta, ([0, 1], [1, 1]))
    with pytest.raises(ConfigError, match="box must be"):
        sosbox.search(range2d, theta, 3.0)
    with pytest.raises(ConfigError, match="not a constraint family"):
        sosbox.search(42, theta, ([0, 0], [1, 1]))
    with pytest.raises(ConfigError, match="unknown setting 'min_sise'"):
        sosbox.search(range2d, theta, ([0, 0], [1, 1]), min_sise=0.1)
    x, a = sympy.symbols("x a")
    sqrt_family = sosbox.QuadraticConstraint("sqrt", (x,), (a,), x**2 - sympy.sqrt(a))
    with pytest.raises(ConfigError, match="exact"):
        sosbox.search(sqrt_family, np.array([[4.0]]), ([0], [3]), verify="exact")


def test_inconsistent_root_gives_an_empty_paving(range2d: sosbox.QuadraticConstraint) -> None:
    # A robot 100 m away measuring 5 m: no point of the initial box is that close to it.
    theta = np.array([[100.0, 0.0, 5.0], [0.0, 0.0, 3.0]])
    result = sosbox.search(range2d, theta, ([-20, -20], [20, 20]), min_size=0.01)
    assert result.complete and result.n_leaves == 0 and result.best is None
    assert result.stats.boxes_evaluated == 1 and result.stats.levels == 0
    assert not result.contains([3.0, 0.0])
    assert json.loads(result.to_json())["best"] is None
