"""The frontier: boxes still in play, and what is known of each (box, measurement) pair.

A pair is *pending*, ``OUT`` or ``IN``.  The two settled states hold on every
sub-box, which is why children start with their parent's knowledge:

* ``OUT``: a verified certificate shows the measurement inconsistent with the
  box; the same certificate holds on any sub-box (a polynomial positive on a
  box is positive on its sub-boxes);
* ``IN``: every constraint of the measurement (inequalities only) holds on
  the whole box, so no sub-box can be inconsistent with it.

Settled pairs never need their measurement again, only their number, so a box
keeps its ``OUT`` count and the list of its *open* (pending) measurements, in
compressed sparse rows (:class:`OpenSets`): memory follows the pairs still
open, not boxes times measurements.  Its ``IN`` count is what remains,
``N - OUT - open``.  Measurements are identified by their *rank* in the fixed
test order (:func:`measurement_chunks`), so the open measurements of a box in
one chunk are a contiguous run of its row.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import Box, FloatArray
from sosbox.splitting.strategies import SplitStrategy

__all__ = [
    "BoolArray",
    "Frontier",
    "MeasurementOrder",
    "OpenSets",
    "first_chunk",
    "measurement_chunks",
]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

#: Measurements are tested in chunks of this size, doubling from one chunk to the next.
FIRST_CHUNK = 8
#: Seed of the fixed pseudo-random order in which measurements are tested.
ORDER_SEED = 20240601


def first_chunk(budget: int) -> int:
    """The size of the first chunk: :data:`FIRST_CHUNK`, or the power of two above ``b``.

    A box is pruned only once more than ``b`` of its measurements are
    ``OUT``, so chunks smaller than ``b + 1`` cannot let any box stop early;
    they would only cost calls.
    """
    return max(FIRST_CHUNK, 1 << max(budget, 0).bit_length())


def measurement_chunks(n_measurements: int, first: int = FIRST_CHUNK) -> list[IntArray]:
    """Measurement indices in chunks of ``first``, twice that, ... of a fixed pseudo-random order.

    Each chunk is sorted.  Small chunks first let a box whose budget is spent
    early skip most measurements; the order is pseudo-random so that it does
    not follow the input's order, and seeded so that the search is
    deterministic.
    """
    order = np.random.default_rng(ORDER_SEED).permutation(n_measurements)
    chunks: list[IntArray] = []
    start, size = 0, first
    while start < n_measurements:
        chunks.append(np.sort(order[start : start + size]))
        start += size
        size *= 2
    return chunks


@dataclass(frozen=True)
class MeasurementOrder:
    """The test order: ``measurement[rank]``, and chunk ``k`` as the ranks ``bounds[k:k+2]``."""

    measurement: IntArray
    bounds: IntArray

    @classmethod
    def of(cls, n_measurements: int, budget: int = 0) -> MeasurementOrder:
        """The order of :func:`measurement_chunks` for budget ``b`` (chunks one after the other)."""
        chunks = measurement_chunks(n_measurements, first_chunk(budget))
        sizes = [c.size for c in chunks]
        measurement = np.concatenate(chunks) if chunks else np.zeros(0, dtype=np.int64)
        return cls(measurement.astype(np.int64), np.cumsum([0, *sizes]).astype(np.int64))

    @property
    def n_measurements(self) -> int:
        """``N``."""
        return int(self.measurement.size)

    def chunks(self) -> list[tuple[int, int]]:
        """The ``[start, stop)`` rank ranges of the chunks."""
        return list(itertools.pairwise(self.bounds.tolist()))


@dataclass(frozen=True)
class OpenSets:
    """Per box, the certified ``OUT`` count and the open measurements (CSR).

    Attributes
    ----------
    offsets
        ``(M + 1,)`` int64: box ``i``'s open measurements are
        ``ranks[offsets[i]:offsets[i + 1]]``.
    ranks
        Open measurements as ranks in the test order, ascending per box (int32).
    counts
        ``(M,)`` int64 number of ``OUT`` measurements per box.
    n_measurements
        ``N``.
    """

    offsets: IntArray
    ranks: NDArray[np.int32]
    counts: IntArray
    n_measurements: int

    @classmethod
    def all_open(cls, boxes: int, n_measurements: int) -> OpenSets:
        """``boxes`` boxes of which nothing is known yet."""
        ranks = np.tile(np.arange(n_measurements, dtype=np.int32), boxes)
        offsets = np.arange(boxes + 1, dtype=np.int64) * n_measurements
        return cls(offsets, ranks, np.zeros(boxes, dtype=np.int64), n_measurements)

    @classmethod
    def concatenate(cls, parts: list[OpenSets]) -> OpenSets:
        """The boxes of ``parts`` in order (at least one part)."""
        shift = np.cumsum([0] + [p.ranks.size for p in parts[:-1]])
        offsets = np.concatenate(
            [parts[0].offsets[:1]] + [p.offsets[1:] + s for p, s in zip(parts, shift, strict=True)]
        )
        return cls(
            offsets.astype(np.int64),
            np.concatenate([p.ranks for p in parts]),
            np.concatenate([p.counts for p in parts]),
            parts[0].n_measurements,
        )

    @classmethod
    def from_rows(
        cls, box_of: IntArray, ranks: NDArray[np.int32], counts: IntArray, n_measurements: int
    ) -> OpenSets:
        """The sets whose entries ``ranks`` (grouped by box, in order) belong to ``box_of``."""
        lengths = np.bincount(box_of, minlength=counts.size)
        offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        return cls(offsets, ranks, counts, n_measurements)

    def __len__(self) -> int:
        return int(self.counts.size)

    @property
    def lengths(self) -> IntArray:
        """``(M,)`` number of open measurements per box."""
        return np.diff(self.offsets)

    @property
    def held(self) -> IntArray:
        """``(M,)`` number of ``IN`` measurements: those neither ``OUT`` nor open."""
        return self.n_measurements - self.counts - self.lengths

    def box_of_entries(self) -> IntArray:
        """The box of each entry of :attr:`ranks`."""
        return np.repeat(np.arange(len(self), dtype=np.int64), self.lengths)

    def take(self, rows: BoolArray | IntArray) -> OpenSets:
        """The sets of the boxes at ``rows`` (a mask, or indices that may repeat)."""
        idx = np.flatnonzero(rows) if rows.dtype == np.bool_ else np.asarray(rows, np.int64)
        lengths = self.lengths[idx]
        offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        starts = np.repeat(self.offsets[idx] - offsets[:-1], lengths)
        entries = starts + np.arange(int(offsets[-1]), dtype=np.int64)
        return OpenSets(offsets, self.ranks[entries], self.counts[idx], self.n_measurements)


@dataclass(frozen=True)
class Frontier:
    """Boxes with what is known of their measurements.

    Attributes
    ----------
    lo, hi
        ``(M, n)`` corners.
    open
        The ``OUT`` counts and open measurements (:class:`OpenSets`).
    """

    lo: FloatArray
    hi: FloatArray
    open: OpenSets

    @classmethod
    def root(cls, box: Box, n_measurements: int) -> Frontier:
        """The initial box, nothing known yet."""
        return cls(
            np.asarray([box.lo], dtype=np.float64),
            np.asarray([box.hi], dtype=np.float64),
            OpenSets.all_open(1, n_measurements),
        )

    @classmethod
    def concatenate(cls, parts: list[Frontier]) -> Frontier:
        """The boxes of ``parts`` in order (at least one part)."""
        return cls(
            np.concatenate([p.lo for p in parts]),
            np.concatenate([p.hi for p in parts]),
            OpenSets.concatenate([p.open for p in parts]),
        )

    @property
    def counts(self) -> IntArray:
        """``(M,)`` int64 number of ``OUT`` measurements per box."""
        return self.open.counts

    def take(self, rows: BoolArray | IntArray) -> Frontier:
        """The boxes at ``rows`` (a mask or indices)."""
        return Frontier(self.lo[rows], self.hi[rows], self.open.take(rows))

    def split(self, strategy: SplitStrategy) -> tuple[FloatArray, FloatArray, OpenSets, int]:
        """Children of every box, each starting with its parent's knowledge.

        Returns ``(lo, hi, open, C)``: ``C`` children per box, those of box
        ``i`` at rows ``i * C`` to ``i * C + C - 1``; they still need
        :meth:`~sosbox.engine.context.SearchContext.evaluate`.
        """
        c_lo, c_hi = strategy.split(self.lo, self.hi)
        M, C, n = c_lo.shape
        inherited = self.open.take(np.repeat(np.arange(M, dtype=np.int64), C))
        return c_lo.reshape(M * C, n), c_hi.reshape(M * C, n), inherited, C

    def __len__(self) -> int:
        return int(self.lo.shape[0])
