"""Frontier states, measurement chunks and the sample-sign test of the per-pair test."""

from __future__ import annotations

import numpy as np
import pytest

from sosbox.core.box import Box
from sosbox.engine.frontier import (
    FIRST_CHUNK,
    Frontier,
    MeasurementOrder,
    OpenSets,
    first_chunk,
    measurement_chunks,
)
from sosbox.engine.pair_test import sample_test
from sosbox.splitting.strategies import SplitStrategy, bisect_longest


def _sets(rows: list[list[int]], counts: list[int], n: int) -> OpenSets:
    """Open sets from their rows of ranks."""
    offsets = np.cumsum([0] + [len(r) for r in rows]).astype(np.int64)
    ranks = np.array([k for r in rows for k in r], dtype=np.int32)
    return OpenSets(offsets, ranks, np.array(counts, dtype=np.int64), n)


def _rows(sets: OpenSets) -> list[list[int]]:
    return [
        sets.ranks[a:b].tolist() for a, b in zip(sets.offsets[:-1], sets.offsets[1:], strict=True)
    ]


def test_children_inherit_their_parents_knowledge() -> None:
    root = Frontier.root(Box.from_bounds([0.0, 0.0], [4.0, 2.0]), 3)
    assert _rows(root.open) == [[0, 1, 2]] and root.counts.tolist() == [0]
    assert root.open.held.tolist() == [0]
    # Box 0: measurement rank 0 OUT, 1 open, 2 IN; box 1: 0 open, 1 and 2 OUT.
    parents = Frontier(
        np.array([[0.0, 0.0], [4.0, 0.0]]),
        np.array([[4.0, 2.0], [6.0, 4.0]]),
        _sets([[1], [0]], [1, 2], 3),
    )
    assert parents.open.held.tolist() == [1, 0] and parents.open.lengths.tolist() == [1, 1]
    lo, hi, known, C = parents.split(SplitStrategy("bisect-longest", bisect_longest))
    assert C == 2 and lo.shape == hi.shape == (4, 2)
    assert _rows(known) == [[1], [1], [0], [0]] and known.counts.tolist() == [1, 1, 2, 2]
    assert np.all(lo[:2] >= parents.lo[0]) and np.all(hi[:2] <= parents.hi[0])
    both = Frontier.concatenate([parents.take(np.array([1])), parents])
    assert len(both) == 3 and _rows(both.open) == [[0], [1], [0]]
    assert both.counts.tolist() == [2, 1, 2]


def test_open_sets_take_repeats_and_masks() -> None:
    sets = _sets([[0, 2, 5], [], [1, 3]], [0, 4, 1], 6)
    assert _rows(sets.take(np.array([2, 0, 2]))) == [[1, 3], [0, 2, 5], [1, 3]]
    assert _rows(sets.take(np.array([False, True, True]))) == [[], [1, 3]]
    assert sets.take(np.array([2, 0, 2])).counts.tolist() == [1, 0, 1]
    assert sets.box_of_entries().tolist() == [0, 0, 0, 2, 2]
    assert sets.held.tolist() == [3, 2, 3]
    assert _rows(OpenSets.all_open(2, 3)) == [[0, 1, 2], [0, 1, 2]]
    empty = sets.take(np.zeros(0, dtype=np.int64))
    assert len(empty) == 0 and empty.ranks.size == 0


def test_the_measurement_order_is_the_chunks_in_turn() -> None:
    order = MeasurementOrder.of(100)
    chunks = measurement_chunks(100)
    assert order.measurement.tolist() == np.concatenate(chunks).tolist()
    assert [stop - start for start, stop in order.chunks()] == [c.size for c in chunks]


@pytest.mark.parametrize("N", [1, 7, 8, 9, 24, 100])
def test_chunks_cover_every_measurement_once_in_doubling_sizes(N: int) -> None:
    chunks = measurement_chunks(N)
    assert sorted(np.concatenate(chunks).tolist()) == list(range(N))
    sizes = [c.size for c in chunks]
    assert all(s == FIRST_CHUNK * 2**i for i, s in enumerate(sizes[:-1]))
    assert all(np.all(np.diff(c) > 0) for c in chunks)
    assert all(np.array_equal(a, b) for a, b in zip(chunks, measurement_chunks(N), strict=True))


def test_sample_test_for_equalities() -> None:
    values = np.array(
        [
            [1.0, 2.0, 3.0],  # one sign: certify f > 0
            [-1.0, -2.0, -0.5],  # one sign: certify -f > 0
            [-1.0, 2.0, 3.0],  # sign change: a root in the box
            [0.0, 2.0, 3.0],  # a zero: a root in the box
        ]
    )
    out, sign, inside = sample_test("eq", values, np.ones(4, dtype=bool))
    assert out.tolist() == [True, True, False, False]
    assert sign[:2].tolist() == [1.0, -1.0]
    assert not inside.any()


def test_sample_test_for_inequalities() -> None:
    values = np.array(
        [
            [-1.0, -2.0, -3.0],  # violated at every sample: try -f > 0
            [-1.0, 2.0, 3.0],  # holds at a sample: not violated everywhere
            [0.0, -2.0, -3.0],  # holds (f = 0) at a sample
            [1.0, 2.0, 3.0],  # may hold everywhere: try f > 0
            [1.0, 2.0, 3.0],  # same, but an earlier constraint refuted "inside"
        ]
    )
    eligible = np.array([True, True, True, True, False])
    out, sign, inside = sample_test("ge", values, eligible)
    assert out.tolist() == [True, False, False, False, False]
    assert np.all(sign == -1.0)
    assert inside.tolist() == [False, False, False, True, False]


def test_the_first_chunk_is_just_above_the_budget() -> None:
    # A box is pruned only after b + 1 OUT measurements: smaller chunks cannot stop one early.
    assert [first_chunk(b) for b in (0, 3, 7, 8, 90, 1000)] == [8, 8, 8, 16, 128, 1024]
    chunks = measurement_chunks(1000, first_chunk(90))
    assert [c.size for c in chunks] == [128, 256, 512, 104]
    assert sorted(np.concatenate(chunks).tolist()) == list(range(1000))
    order = MeasurementOrder.of(1000, 90)
    assert order.chunks() == [(0, 128), (128, 384), (384, 896), (896, 1000)]


def test_the_chunking_does_not_change_a_search(monkeypatch: pytest.MonkeyPatch) -> None:
    """Survivors are tested on every measurement whatever the chunks: same leaves."""
    from suite_support import bounded_range_family

    import sosbox
    import sosbox.engine.frontier as frontier

    rng = np.random.default_rng(4)
    robots = rng.uniform(-10.0, 10.0, (60, 2))
    r = np.linalg.norm(robots - [1.0, 2.0], axis=1) + rng.uniform(-0.3, 0.3, 60)
    r[:6] += 5.0
    theta = np.column_stack([robots, r, np.full(60, 0.4)])
    family = bounded_range_family()
    settings = {"min_size": 1e-3, "outlier_fraction": 0.2}
    budget_sized = sosbox.search(family, theta, ([-12, -12], [12, 12]), **settings)
    monkeypatch.setattr(frontier, "first_chunk", lambda budget: frontier.FIRST_CHUNK)
    eights = sosbox.search(family, theta, ([-12, -12], [12, 12]), **settings)
    for field in ("leaves_lo", "leaves_hi", "leaf_outliers", "leaf_kinds"):
        assert np.array_equal(getattr(budget_sized, field), getattr(eights, field)), field
    assert budget_sized.stats.boxes_evaluated == eights.stats.boxes_evaluated
