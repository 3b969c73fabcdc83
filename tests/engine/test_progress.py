"""In-search progress: one report per level from the engine, checked against the result."""

from __future__ import annotations

import itertools

import numpy as np
from core_helpers import range_parameters, ranges
from numpy.typing import NDArray

import sosbox
from sosbox import Box, ConstraintFamily, QuadraticConstraint
from sosbox.engine.leaves import LEAF_KINDS
from sosbox.engine.progress import LevelReport
from sosbox.engine.result import SearchResult

FloatArray = NDArray[np.float64]


def _robots(seed: int, truth: FloatArray, count: int) -> FloatArray:
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(count, truth.size))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return truth + direction * rng.uniform(5.0, 30.0, (count, 1))


def _bounded(count: int = 40, bound: float = 0.3, seed: int = 3) -> FloatArray:
    truth = np.array([2.5, -1.25])
    robots = _robots(seed, truth, count)
    noisy = ranges(truth, robots) + np.random.default_rng(seed + 1).uniform(-bound, bound, count)
    return np.column_stack([robots, noisy, np.full(count, bound)])


def _search(
    family: object, theta: FloatArray, box: Box, **kw: object
) -> tuple[SearchResult, list[LevelReport]]:
    reports: list[LevelReport] = []
    result = sosbox.search(family, theta, box, progress=reports.append, **kw)
    return result, reports


def _kinds(result: SearchResult) -> dict[str, int]:
    return {k: int(np.sum(result.leaf_kinds == i)) for i, k in enumerate(LEAF_KINDS)}


def test_one_report_per_level_alive_is_the_next_frontier(bounded_range2d: ConstraintFamily) -> None:
    box = Box.from_bounds([-20.0, -20.0], [20.0, 20.0])
    result, reports = _search(bounded_range2d, _bounded(), box, min_size=1e-2, record_explored=True)
    assert result.complete and result.stats.levels > 5
    assert [r.level for r in reports] == list(range(1, result.stats.levels + 1))
    # The explored boxes are the frontier at the start of each level: a second path.
    assert len(result.explored) == len(reports)
    nexts = [lo.shape[0] for lo, _ in result.explored[1:]] + [0]
    assert [r.alive for r in reports] == nexts
    for before, after in itertools.pairwise(reports):
        # A level that splits evaluates children; the last one only settles leaves.
        assert before.boxes < after.boxes or after.alive == 0
        assert before.tests <= after.tests
        assert before.solves <= after.solves and before.elapsed <= after.elapsed
        assert all(before.leaves[k] <= after.leaves[k] for k in LEAF_KINDS)
    assert set(reports[-1].leaves) == set(LEAF_KINDS)


def test_the_last_report_counts_the_leaves_and_tests_of_the_result(
    range2d: QuadraticConstraint,
) -> None:
    """Noisy exact ranges: all dead ends, no tightening, so the last report is the result."""
    rng = np.random.default_rng(2)
    truth = np.array([0.0, 3.1])
    robots = _robots(5, truth, 40)
    theta = range_parameters(robots, ranges(truth, robots) + rng.normal(0.0, 0.01, 40))
    box = Box.from_bounds([-8.0, -8.0], [8.0, 8.0])
    result, reports = _search(range2d, theta, box, min_size=1e-3)
    assert result.stats.tightened == 0 and result.n_leaves > 0
    last = reports[-1]
    assert last.leaves == _kinds(result) and last.settled == result.n_leaves
    assert (last.tests, last.solves, last.boxes) == (
        result.stats.tests,
        result.stats.solves,
        result.stats.boxes_evaluated,
    )
    assert last.alive == 0 and len(reports) == result.stats.levels


def test_a_guard_reports_the_level_it_stops_with_its_unfinished_boxes(
    bounded_range2d: ConstraintFamily,
) -> None:
    theta = _bounded(count=50, bound=0.5, seed=9)
    box = Box.from_bounds([-16.0, -16.0], [16.0, 16.0])
    result, reports = _search(bounded_range2d, theta, box, min_size=1e-8, max_boxes=3000)
    assert result.stop_reason == "max_boxes"
    assert len(reports) == result.stats.levels
    last = reports[-1]
    assert last.leaves == _kinds(result) and last.leaves["unfinished"] > 0
    assert last.alive == 0 and last.boxes == result.stats.boxes_evaluated


def test_a_guard_on_the_first_split_reports_the_root_unfinished(
    bounded_range2d: ConstraintFamily,
) -> None:
    box = Box.from_bounds([-16.0, -16.0], [16.0, 16.0])
    result, reports = _search(bounded_range2d, _bounded(), box, max_boxes=1)
    assert result.stop_reason == "max_boxes" and result.stats.levels == 1
    # The first level's split does not fit: that level is reported, with the root unfinished.
    assert len(reports) == 1 and reports[0].leaves["unfinished"] == 1


def test_progress_does_not_change_the_result(bounded_range2d: ConstraintFamily) -> None:
    box = Box.from_bounds([-20.0, -20.0], [20.0, 20.0])
    theta = _bounded()
    quiet = sosbox.search(bounded_range2d, theta, box, min_size=1e-2)
    watched, reports = _search(bounded_range2d, theta, box, min_size=1e-2)
    assert reports
    assert np.array_equal(quiet.leaves_lo, watched.leaves_lo)
    assert np.array_equal(quiet.leaves_hi, watched.leaves_hi)
    assert quiet.stats == watched.stats


def test_describe_names_the_level_alive_leaves_tests_and_time() -> None:
    report = LevelReport(
        level=7,
        alive=120,
        leaves={"resolved": 30, "dead_end": 6, "unfinished": 0, "inside": 0},
        boxes=900,
        tests=3400,
        solves=12,
        elapsed=1.234,
    )
    assert report.settled == 36
    assert report.describe() == (
        "level 7: 120 alive, 36 leaves (30 resolved, 6 dead end), 900 boxes, "
        "3400 tests, 12 solves, 1.23 s"
    )
