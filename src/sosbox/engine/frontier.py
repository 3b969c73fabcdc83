"""The frontier: boxes still in play, what is known of each (box, measurement) pair.

A frontier of ``M`` boxes over ``N`` measurements holds an ``(M, N)`` int8
array of :class:`MeasurementState` values and, per box, the number of
measurements in state ``OUT``.  Both states other than ``PENDING`` hold on
every sub-box, which is why children start with their parent's row
(:meth:`Frontier.split`):

* ``OUT``: a verified certificate shows the measurement inconsistent with the
  box; the same certificate holds on any sub-box (a polynomial positive on a
  box is positive on its sub-boxes);
* ``IN``: every constraint of the measurement (inequalities only) holds on
  the whole box, so no sub-box can be inconsistent with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import Box, FloatArray
from sosbox.splitting.strategies import SplitStrategy

__all__ = ["BoolArray", "Frontier", "MeasurementState", "StateArray", "measurement_chunks"]

BoolArray = NDArray[np.bool_]
StateArray = NDArray[np.int8]

#: Measurements are tested in chunks of this size, doubling from one chunk to the next.
FIRST_CHUNK = 8
#: Seed of the fixed pseudo-random order in which measurements are tested.
ORDER_SEED = 20240601


class MeasurementState(IntEnum):
    """What is known of one (box, measurement) pair; stored as int8.

    ``PENDING`` is 0, so ``np.count_nonzero(state)`` counts the settled pairs.
    """

    PENDING = 0
    #: Certified (and verified) inconsistent with the box.
    OUT = 1
    #: Every constraint proven to hold on the whole box (inequality families only).
    IN = 2


@dataclass(frozen=True)
class Frontier:
    """Boxes with their measurement states and certified outlier counts.

    Attributes
    ----------
    lo, hi
        ``(M, n)`` corners.
    state
        ``(M, N)`` int8 :class:`MeasurementState` per (box, measurement).
    counts
        ``(M,)`` int64 number of ``OUT`` measurements per box.
    """

    lo: FloatArray
    hi: FloatArray
    state: StateArray
    counts: NDArray[np.int64]

    @classmethod
    def root(cls, box: Box, n_measurements: int) -> Frontier:
        """The initial box, nothing known yet."""
        return cls(
            np.asarray([box.lo], dtype=np.float64),
            np.asarray([box.hi], dtype=np.float64),
            np.zeros((1, n_measurements), dtype=np.int8),
            np.zeros(1, dtype=np.int64),
        )

    @classmethod
    def concatenate(cls, parts: list[Frontier]) -> Frontier:
        """The boxes of ``parts`` in order (at least one part)."""
        return cls(
            np.concatenate([p.lo for p in parts]),
            np.concatenate([p.hi for p in parts]),
            np.concatenate([p.state for p in parts]),
            np.concatenate([p.counts for p in parts]),
        )

    def take(self, rows: BoolArray | NDArray[np.int64]) -> Frontier:
        """The boxes at ``rows`` (a mask or indices)."""
        return Frontier(self.lo[rows], self.hi[rows], self.state[rows], self.counts[rows])

    def split(self, strategy: SplitStrategy) -> tuple[FloatArray, FloatArray, StateArray, int]:
        """Children of every box, each starting with its parent's states.

        Returns ``(lo, hi, state, C)``: ``C`` children per box, those of box
        ``i`` at rows ``i * C`` to ``i * C + C - 1``; their states still need
        :meth:`~sosbox.engine.context.SearchContext.evaluate`.
        """
        c_lo, c_hi = strategy.split(self.lo, self.hi)
        M, C, n = c_lo.shape
        state = np.repeat(self.state, C, axis=0)
        return c_lo.reshape(M * C, n), c_hi.reshape(M * C, n), state, C

    def __len__(self) -> int:
        return int(self.lo.shape[0])


def measurement_chunks(n_measurements: int) -> list[NDArray[np.int64]]:
    """Measurement indices in chunks of 8, 16, 32, ... of a fixed pseudo-random order.

    Each chunk is sorted.  Small chunks first let a box whose budget is spent
    early skip most measurements; the order is pseudo-random so that it does
    not follow the input's order, and seeded so that the search is
    deterministic.
    """
    order = np.random.default_rng(ORDER_SEED).permutation(n_measurements)
    chunks: list[NDArray[np.int64]] = []
    start, size = 0, FIRST_CHUNK
    while start < n_measurements:
        chunks.append(np.sort(order[start : start + size]))
        start += size
        size *= 2
    return chunks
