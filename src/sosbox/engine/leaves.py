"""Leaves of a paving: boxes the search stopped at, with their kind and outlier count."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray

__all__ = ["LEAF_KINDS", "LeafKind", "LeafSet", "corner_order"]


class LeafKind(IntEnum):
    """Why the search stopped at a box.

    ``RESOLVED``: it survived and reached ``min_size``; ``DEAD_END``: it
    survived but none of its children did (after the fallback split too);
    ``UNFINISHED``: it was still on the frontier when a guard stopped the
    search; ``INSIDE``: at least ``N - b`` measurements are proven to hold on
    the whole box, so every point of it violates at most ``b`` and it is kept
    whole (it is above ``min_size``: a smaller box is ``RESOLVED``).  The
    values are those of :attr:`SearchResult.leaf_kinds
    <sosbox.engine.result.SearchResult.leaf_kinds>`.
    """

    RESOLVED = 0
    DEAD_END = 1
    UNFINISHED = 2
    INSIDE = 3

    @property
    def label(self) -> str:
        """The name used in JSON and reports (``"resolved"``, ``"dead_end"``, ...)."""
        return self.name.lower()

    @property
    def settles(self) -> bool:
        """Whether the search ended here at the resolution or proved the box inside."""
        return self in (LeafKind.RESOLVED, LeafKind.INSIDE)


#: Leaf kind names indexed by :class:`LeafKind` value.
LEAF_KINDS = tuple(kind.label for kind in LeafKind)


def corner_order(lo: FloatArray, hi: FloatArray, *ties: NDArray[np.integer]) -> NDArray[np.intp]:
    """The canonical order of boxes: lower corner (first axis first), upper corner, ``ties``.

    Only equal rows keep their relative order, so the order does not depend
    on the order the boxes came in: a search split into subtrees, once
    merged, lists its boxes as the serial search does.
    """
    n = lo.shape[1]
    keys = (*reversed(ties), *(hi[:, k] for k in reversed(range(n))))
    return np.lexsort((*keys, *(lo[:, k] for k in reversed(range(n)))))


@dataclass(frozen=True)
class LeafSet:
    """Leaves as parallel arrays, one row per leaf.

    Attributes
    ----------
    lo, hi
        ``(L, n)`` corners.
    outliers
        ``(L,)`` int64 counts of measurements certified inconsistent with the
        leaf (exact for survivors: every measurement was tested or inherited).
    kind
        ``(L,)`` int8 :class:`LeafKind` values.
    """

    lo: FloatArray
    hi: FloatArray
    outliers: NDArray[np.int64]
    kind: NDArray[np.int8]

    @classmethod
    def of(
        cls, kind: LeafKind, lo: FloatArray, hi: FloatArray, outliers: NDArray[np.integer]
    ) -> LeafSet:
        """Leaves all of one ``kind``."""
        return cls(lo, hi, outliers.astype(np.int64), np.full(lo.shape[0], kind, dtype=np.int8))

    @classmethod
    def empty(cls, n: int) -> LeafSet:
        """No leaves, in ``n`` dimensions."""
        return cls(
            np.zeros((0, n)), np.zeros((0, n)), np.zeros(0, dtype=np.int64), np.zeros(0, np.int8)
        )

    @classmethod
    def concatenate(cls, parts: Sequence[LeafSet], n: int) -> LeafSet:
        """The leaves of ``parts`` in order (no parts: :meth:`empty`)."""
        if not parts:
            return cls.empty(n)
        return cls(
            np.concatenate([p.lo for p in parts]),
            np.concatenate([p.hi for p in parts]),
            np.concatenate([p.outliers for p in parts]),
            np.concatenate([p.kind for p in parts]),
        )

    def select(self, rows: NDArray[np.bool_] | NDArray[np.integer]) -> LeafSet:
        """The leaves at ``rows`` (a mask or indices, in that order)."""
        return LeafSet(self.lo[rows], self.hi[rows], self.outliers[rows], self.kind[rows])

    def by_kind(self) -> LeafSet:
        """The same leaves grouped by kind (stable: each kind keeps its order)."""
        return self.select(np.argsort(self.kind, kind="stable"))

    def sorted_by_corner(self) -> LeafSet:
        """The same leaves in the canonical order (:func:`corner_order`: lower corner first,
        then upper corner, kind and outlier count)."""
        return self.select(corner_order(self.lo, self.hi, self.kind, self.outliers))

    def __len__(self) -> int:
        return int(self.lo.shape[0])
