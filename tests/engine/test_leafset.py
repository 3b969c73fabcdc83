"""Leaf kinds and LeafSet: names kept for JSON, order-preserving helpers."""

from __future__ import annotations

import numpy as np

from sosbox.engine.leaves import LEAF_KINDS, LeafKind, LeafSet
from sosbox.engine.result import LEAF_KINDS as RESULT_LEAF_KINDS


def _leaves(kind: LeafKind, corners: list[tuple[float, float]], outliers: int) -> LeafSet:
    lo = np.array(corners, dtype=np.float64)
    return LeafSet.of(kind, lo, lo + 1.0, np.full(len(corners), outliers, dtype=np.int64))


def test_leaf_kind_names_and_values_are_unchanged() -> None:
    assert LEAF_KINDS == ("resolved", "dead_end", "unfinished", "inside")
    assert RESULT_LEAF_KINDS is LEAF_KINDS
    assert [int(k) for k in LeafKind] == [0, 1, 2, 3]
    assert [k.settles for k in LeafKind] == [True, False, False, True]
    assert [LEAF_KINDS[k] for k in LeafKind] == [k.label for k in LeafKind]
    assert LEAF_KINDS.index("dead_end") == LeafKind.DEAD_END


def test_concatenate_keeps_order_and_dtypes() -> None:
    a = _leaves(LeafKind.RESOLVED, [(0.0, 0.0), (2.0, 0.0)], 1)
    b = _leaves(LeafKind.DEAD_END, [(1.0, 5.0)], 3)
    both = LeafSet.concatenate([a, LeafSet.empty(2), b], 2)
    assert len(both) == 3
    assert both.lo.tolist() == [[0.0, 0.0], [2.0, 0.0], [1.0, 5.0]]
    assert both.outliers.tolist() == [1, 1, 3] and both.outliers.dtype == np.int64
    assert both.kind.tolist() == [0, 0, 1] and both.kind.dtype == np.int8


def test_empty_has_the_result_shapes() -> None:
    empty = LeafSet.concatenate([], 3)
    assert len(empty) == 0 and empty.lo.shape == empty.hi.shape == (0, 3)
    assert empty.lo.dtype == np.float64 and empty.kind.dtype == np.int8
    assert len(empty.sorted_by_corner()) == 0


def test_select_by_kind_and_sorted_by_corner() -> None:
    leaves = LeafSet.concatenate(
        [
            _leaves(LeafKind.UNFINISHED, [(3.0, 0.0)], 0),
            _leaves(LeafKind.RESOLVED, [(1.0, 2.0), (1.0, 1.0)], 1),
            _leaves(LeafKind.DEAD_END, [(0.0, 9.0)], 2),
            _leaves(LeafKind.RESOLVED, [(5.0, 5.0)], 4),
        ],
        2,
    )
    assert leaves.select(np.array([4, 0])).lo.tolist() == [[5.0, 5.0], [3.0, 0.0]]
    assert leaves.select(leaves.kind == LeafKind.RESOLVED).outliers.tolist() == [1, 1, 4]
    grouped = leaves.by_kind()  # stable within a kind
    assert grouped.kind.tolist() == [0, 0, 0, 1, 2]
    assert grouped.lo.tolist() == [[1.0, 2.0], [1.0, 1.0], [5.0, 5.0], [0.0, 9.0], [3.0, 0.0]]
    ordered = leaves.sorted_by_corner()  # first axis first, then the second
    assert ordered.lo.tolist() == [[0.0, 9.0], [1.0, 1.0], [1.0, 2.0], [3.0, 0.0], [5.0, 5.0]]
    assert ordered.kind.tolist() == [1, 0, 0, 2, 0]
