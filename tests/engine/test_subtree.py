"""A search split into subtrees, searched apart and merged, is the serial search.

The expectation is the serial :func:`sosbox.search` of the same case: the
merged result must equal it exactly (leaf arrays, kinds, outlier counts,
clusters, best box, counters), whether the pieces run one after the other in
this process or in two spawned worker processes.
"""

from __future__ import annotations

import multiprocessing
import pickle
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace

import numpy as np
import pytest
import subtree_support as support
from subtree_support import CASES, case, serial

import sosbox.api as api
from sosbox import ConfigError, SearchResult
from sosbox.engine.leaves import LeafKind, LeafSet
from sosbox.engine.progress import LevelReport
from sosbox.engine.subtree import SubtreeSplit


def assert_same(merged: SearchResult, expected: SearchResult) -> None:
    """Equal paving, clusters, best box, counters and stop reason (not ``elapsed``)."""
    np.testing.assert_array_equal(merged.leaves_lo, expected.leaves_lo)
    np.testing.assert_array_equal(merged.leaves_hi, expected.leaves_hi)
    np.testing.assert_array_equal(merged.leaf_kinds, expected.leaf_kinds)
    np.testing.assert_array_equal(merged.leaf_outliers, expected.leaf_outliers)
    assert merged.clusters == expected.clusters
    assert merged.best == expected.best
    assert merged.stats == expected.stats
    assert merged.stop_reason == expected.stop_reason
    assert merged.backend_info == expected.backend_info
    assert merged.settings == expected.settings
    assert merged.initial_box == expected.initial_box


def split_of(name: str, pieces: int, **overrides: object) -> SubtreeSplit:
    c = case(name)
    return api.split_search(c.family, c.theta, c.box, pieces, **{**c.settings, **overrides})


def finish(
    name: str, done: SubtreeSplit, results: list[SearchResult], **overrides: object
) -> SearchResult:
    c = case(name)
    return api.finish_split(done, results, c.family, c.theta, **{**c.settings, **overrides})


def assert_really_split(done: SubtreeSplit, pieces: int, results: list[SearchResult]) -> None:
    """The test means something: every piece has boxes and the pieces did most of the work."""
    assert len(done.pieces) == pieces and all(len(p) > 0 for p in done.pieces)
    work = sum(r.stats.boxes_evaluated for r in results)
    assert work > done.prefix.stats.boxes_evaluated
    assert sum(r.n_leaves for r in results) > done.prefix.n_leaves


@pytest.fixture(scope="module")
def pool() -> Iterator[ProcessPoolExecutor]:
    """Two spawned workers: a piece carries everything it needs, nothing is inherited."""
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as executor:
        yield executor


@pytest.mark.parametrize("pieces", [2, 3, 4])
@pytest.mark.parametrize("name", CASES)
def test_pieces_searched_one_after_the_other_merge_into_the_serial_result(
    name: str, pieces: int
) -> None:
    expected = serial(name)
    done = split_of(name, pieces)
    results = [support.search_piece(name, p, {}) for p in done.pieces]
    assert_really_split(done, pieces, results)
    assert all(r.clusters == [] for r in results)  # clusters belong to the whole paving
    assert_same(finish(name, done, results), expected)
    assert expected.contains(case(name).truth)


@pytest.mark.parametrize("name", CASES)
def test_pieces_searched_in_two_worker_processes_merge_into_the_serial_result(
    name: str, pool: ProcessPoolExecutor
) -> None:
    expected = serial(name)
    for pieces in (2, 3, 4):
        done = split_of(name, pieces)
        futures = [pool.submit(support.search_piece, name, p, {}) for p in done.pieces]
        results = [f.result() for f in futures]
        assert_really_split(done, pieces, results)
        assert_same(finish(name, done, results), expected)


def test_merge_alone_is_exact_without_tightening_and_finish_tightens_once() -> None:
    """Tightening looks at the whole paving: it is done after the merge, not per piece."""
    for name in CASES:
        expected = serial(name)
        done = split_of(name, 2)
        merged = SearchResult.merge(
            [done.prefix, *(support.search_piece(name, p, {}) for p in done.pieces)]
        )
        if expected.stats.tightened == 0:
            assert_same(merged, expected)
        else:
            # The scale case tightens: the raw merge still holds the loose leaves.
            assert name == "scale"
            assert merged.stats.tightened == 0 and merged.n_leaves != expected.n_leaves
    assert serial("scale").stats.tightened > 0


def test_explored_boxes_merge_level_by_level() -> None:
    name = "scale"  # fallback splits put rescued boxes out of parent order in the serial levels
    expected = serial(name, record_explored=True)
    done = split_of(name, 3, record_explored=True)
    results = [support.search_piece(name, p, {"record_explored": True}) for p in done.pieces]
    merged = finish(name, done, results, record_explored=True)
    assert len(merged.explored) == len(expected.explored) == expected.stats.levels
    for (lo, hi), (want_lo, want_hi) in zip(merged.explored, expected.explored, strict=True):
        np.testing.assert_array_equal(lo, want_lo)
        np.testing.assert_array_equal(hi, want_hi)
    # Every box a piece explored lies at or below the split's depth.
    level = done.pieces[0].level
    assert all(r.explored[k][0].shape[0] == 0 for r in results for k in range(level))


def test_search_split_with_an_executor_is_the_serial_result() -> None:
    name = "range3d"
    c = case(name)
    expected = serial(name)
    with ThreadPoolExecutor(2) as executor:
        threaded = api.search_split(c.family, c.theta, c.box, 3, executor=executor, **c.settings)
    in_process = api.search_split(c.family, c.theta, c.box, 3, **c.settings)
    assert_same(threaded, expected)
    assert_same(in_process, expected)
    assert threaded.elapsed > 0.0


def test_a_piece_pickles_small_and_searches_the_same_after_a_round_trip() -> None:
    name = "range2d-outliers"
    done = split_of(name, 2)
    piece = done.pieces[0]
    data = pickle.dumps(piece)
    copy = pickle.loads(data)
    np.testing.assert_array_equal(copy.frontier.open.ranks, piece.frontier.open.ranks)
    # Boxes, their open measurements (int32) and a few numbers: nothing per measurement else.
    payload = piece.frontier.lo.nbytes * 2 + piece.frontier.open.ranks.nbytes
    assert len(data) < payload + 4096
    assert_same(support.search_piece(name, copy, {}), support.search_piece(name, piece, {}))


def test_a_search_that_ends_before_the_split_is_its_own_prefix() -> None:
    """Few boxes: no pieces, and finishing the prefix alone is the serial search."""
    name = "range2d-outliers"
    done = split_of(name, 2, boxes_per_piece=10_000)
    assert done.pieces == ()
    assert_same(finish(name, done, []), serial(name))


def test_max_boxes_is_a_limit_of_the_whole_split_search() -> None:
    name = "range3d"
    c = case(name)
    full = serial(name).stats.boxes_evaluated
    limit = full // 2
    cut = serial(name, max_boxes=limit)
    assert cut.stop_reason == "max_boxes"
    for pieces in (2, 3, 4):
        done = split_of(name, pieces, max_boxes=limit)
        shares = [p.max_boxes for p in done.pieces]
        assert sum(shares) + done.prefix.stats.boxes_evaluated == limit
        results = [support.search_piece(name, p, {"max_boxes": limit}) for p in done.pieces]
        assert all(
            r.stats.boxes_evaluated <= p.max_boxes
            for r, p in zip(results, done.pieces, strict=True)
        )
        merged = finish(name, done, results, max_boxes=limit)
        assert merged.stats.boxes_evaluated <= limit
        assert merged.stop_reason == "max_boxes"
        assert np.any(merged.leaf_kinds == LeafKind.UNFINISHED)
        # Sound all the same: the truth is in a leaf that is not a dead end.
        alive = merged.leaf_kinds != LeafKind.DEAD_END
        assert np.any(
            np.all(
                (merged.leaves_lo[alive] <= c.truth) & (c.truth <= merged.leaves_hi[alive]), axis=1
            )
        )


def test_max_boxes_reached_before_the_split_gives_the_serial_result() -> None:
    name = "range3d"
    expected = serial(name, max_boxes=40)
    assert expected.stop_reason == "max_boxes"
    done = split_of(name, 2, max_boxes=40, boxes_per_piece=50)
    assert done.pieces == ()
    assert_same(finish(name, done, [], max_boxes=40), expected)


def test_a_piece_started_after_the_deadline_leaves_its_boxes_unfinished() -> None:
    name = "range2d-outliers"
    done = split_of(name, 2, time_budget=600.0)
    deadline = done.pieces[0].deadline
    assert deadline is not None and deadline > time.time()
    late = replace(done.pieces[1], deadline=time.time() - 1.0)
    on_time = support.search_piece(name, done.pieces[0], {"time_budget": 600.0})
    stopped = support.search_piece(name, late, {"time_budget": 600.0})
    assert on_time.stop_reason == "exhausted"
    assert stopped.stop_reason == "time_budget" and stopped.stats.boxes_evaluated == 0
    assert np.all(stopped.leaf_kinds == LeafKind.UNFINISHED)
    want = LeafSet(late.frontier.lo, late.frontier.hi, late.frontier.counts, stopped.leaf_kinds)
    got = LeafSet(stopped.leaves_lo, stopped.leaves_hi, stopped.leaf_outliers, stopped.leaf_kinds)
    np.testing.assert_array_equal(got.lo, want.sorted_by_corner().lo)
    merged = finish(name, done, [on_time, stopped], time_budget=600.0)
    assert merged.stop_reason == "time_budget" and not merged.complete
    assert merged.stats.tightened == 0


def test_merge_refuses_parts_of_different_searches() -> None:
    a, b = serial("range2d-outliers"), serial("range2d-outliers", min_size=1e-3)
    with pytest.raises(ValueError, match="settings differ"):
        SearchResult.merge([a, b])
    with pytest.raises(ValueError, match="family differ"):
        SearchResult.merge([a, serial("quadratic")])
    with pytest.raises(ValueError, match="at least one part"):
        SearchResult.merge([])


@pytest.mark.parametrize("pieces", [0, -1, 2.5, True])
def test_a_bad_number_of_pieces_is_a_config_error(pieces: object) -> None:
    c = case("range2d-outliers")
    with pytest.raises(ConfigError, match="pieces"):
        api.split_search(c.family, c.theta, c.box, pieces, **c.settings)  # type: ignore[arg-type]


def test_finish_wants_one_result_per_piece() -> None:
    done = split_of("range2d-outliers", 2)
    with pytest.raises(ValueError, match="2 pieces but 1 results"):
        finish("range2d-outliers", done, [done.prefix])


def test_the_canonical_leaf_order_does_not_depend_on_the_input_order() -> None:
    result = serial("scale")
    leaves = LeafSet(result.leaves_lo, result.leaves_hi, result.leaf_outliers, result.leaf_kinds)
    rng = np.random.default_rng(3)
    for _ in range(5):
        shuffled = leaves.select(rng.permutation(len(leaves))).sorted_by_corner()
        np.testing.assert_array_equal(shuffled.lo, leaves.lo)
        np.testing.assert_array_equal(shuffled.hi, leaves.hi)
        np.testing.assert_array_equal(shuffled.kind, leaves.kind)
    # Ties on the lower corner are broken by the upper corner, then kind and outliers.
    lo = np.zeros((3, 2))
    hi = np.array([[2.0, 1.0], [1.0, 1.0], [1.0, 1.0]])
    tied = LeafSet(lo, hi, np.array([0, 2, 1]), np.array([0, 1, 1], dtype=np.int8))
    ordered = tied.sorted_by_corner()
    np.testing.assert_array_equal(ordered.hi[:, 0], [1.0, 1.0, 2.0])
    np.testing.assert_array_equal(ordered.outliers, [1, 2, 0])


def test_a_piece_searched_with_other_data_is_a_config_error() -> None:
    done = split_of("range2d-outliers", 2)
    c = case("range2d-outliers")
    with pytest.raises(ConfigError, match="search of 80 measurements, got 79"):
        api.search_piece(done.pieces[0], c.family, c.theta[:79], **c.settings)


def test_the_deadline_is_the_split_searchs_even_without_pieces() -> None:
    """Tightening after a split that never split still keeps to the time budget."""
    before = time.time()
    done = split_of("range2d-outliers", 2, boxes_per_piece=10_000, time_budget=600.0)
    assert done.pieces == () and done.deadline is not None
    assert before + 600.0 <= done.deadline <= time.time() + 600.0
    assert split_of("range2d-outliers", 2).deadline is None


class Recorder(list[tuple[int, int]]):
    """A progress callback that keeps each report's level and boxes alive after it."""

    def __call__(self, report: LevelReport) -> None:
        self.append((report.level, report.alive))


def test_progress_counts_levels_from_the_root_in_every_piece() -> None:
    name = "range3d"
    c = case(name)
    serial_levels, prefix_levels = Recorder(), Recorder()
    api.search(c.family, c.theta, c.box, progress=serial_levels, **c.settings)
    done = api.split_search(c.family, c.theta, c.box, 2, progress=prefix_levels, **c.settings)
    assert prefix_levels[-1] == (done.pieces[0].level, sum(len(p) for p in done.pieces))
    per_level: dict[int, int] = {}
    for piece in done.pieces:
        seen = Recorder()
        api.search_piece(piece, c.family, c.theta, progress=seen, **c.settings)
        assert seen[0][0] == piece.level + 1
        for level, alive in seen:
            per_level[level] = per_level.get(level, 0) + alive
    # The prefix's levels, then each level's open boxes shared out among the pieces.
    assert prefix_levels + sorted(per_level.items()) == serial_levels
