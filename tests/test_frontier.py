"""Frontier states, measurement chunks and the sample-sign test of the per-pair test."""

from __future__ import annotations

import numpy as np
import pytest

from sosbox.core.box import Box
from sosbox.engine.frontier import FIRST_CHUNK, Frontier, MeasurementState, measurement_chunks
from sosbox.engine.pair_test import sample_test
from sosbox.splitting.strategies import SplitStrategy, bisect_longest

OUT, IN, PENDING = MeasurementState.OUT, MeasurementState.IN, MeasurementState.PENDING


def test_pending_is_zero() -> None:
    assert (int(PENDING), int(OUT), int(IN)) == (0, 1, 2)


def test_children_inherit_their_parents_states() -> None:
    root = Frontier.root(Box.from_bounds([0.0, 0.0], [4.0, 2.0]), 3)
    assert root.state.tolist() == [[0, 0, 0]] and root.counts.tolist() == [0]
    parents = Frontier(
        np.array([[0.0, 0.0], [4.0, 0.0]]),
        np.array([[4.0, 2.0], [6.0, 4.0]]),
        np.array([[OUT, PENDING, IN], [PENDING, OUT, OUT]], dtype=np.int8),
        np.array([1, 2], dtype=np.int64),
    )
    lo, hi, state, C = parents.split(SplitStrategy("bisect-longest", bisect_longest))
    assert C == 2 and lo.shape == hi.shape == (4, 2)
    assert state.tolist() == [[1, 0, 2], [1, 0, 2], [0, 1, 1], [0, 1, 1]]
    assert np.all(lo[:2] >= parents.lo[0]) and np.all(hi[:2] <= parents.hi[0])
    assert len(Frontier.concatenate([parents.take(np.array([1])), parents])) == 3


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
