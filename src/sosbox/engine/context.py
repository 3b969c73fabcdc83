"""What one search shares across its levels, and box evaluation.

:meth:`SearchContext.evaluate` settles a batch of boxes:

* **Inheritance.**  Boxes arrive with the states their parent settled
  (:mod:`sosbox.engine.frontier`); those pairs are not tested again
  (``stats.inherited``), and ``OUT`` ones already count.
* **Chunks and early exit.**  Pending measurements are tested chunk by chunk
  (:func:`~sosbox.engine.frontier.measurement_chunks`: 8, 16, 32, ...).  Before
  each chunk, boxes with more than ``b`` certified outliers are dropped from
  testing: they are pruned whatever the remaining measurements say.  So every
  measurement of a surviving box was tested or inherited and its count is
  exact; a pruned box's count is only a lower bound.
* **Batches.**  All pending pairs of a chunk go to
  :class:`~sosbox.engine.pair_test.PairTest` together,
  at most :data:`MAX_PAIRS` per call; the deadline is checked after each.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox.backends.base import Backend
from sosbox.core.box import FloatArray
from sosbox.core.certificate import VerifyMode
from sosbox.core.settings import Settings
from sosbox.core.template import FamilyTemplate
from sosbox.engine.backend_call import BackendCall, StopSearch
from sosbox.engine.frontier import (
    BoolArray,
    Frontier,
    MeasurementState,
    StateArray,
    measurement_chunks,
)
from sosbox.engine.pair_test import PairTest
from sosbox.engine.resolution import Resolution
from sosbox.engine.result import SearchStats
from sosbox.engine.separable_test import SeparablePairTest

__all__ = ["MAX_PAIRS", "SearchContext"]

#: Most (box, measurement) pairs per :class:`PairTest` call (and so per backend call).
MAX_PAIRS = 65_536


class SearchContext:
    """Settings, budget, counters, backend call and pair test of one search.

    Parameters
    ----------
    family
        Numeric template of the constraint family.
    parameters
        ``(N, p)`` checked measurement parameters.
    backend
        Decides positivity problems (through :class:`BackendCall`).
    settings
        The search's settings; the ``time_budget`` deadline starts now.  A
        ``min_width`` of another length than the family's unknowns is a
        :class:`~sosbox.errors.ConfigError`.

    Attributes
    ----------
    budget
        ``b``: a box survives while at most ``b`` measurements are ``OUT``.
    resolution
        When a box is resolved and which axes may be split
        (:class:`~sosbox.engine.resolution.Resolution`).
    test_pairs
        The per-pair test: :class:`~sosbox.engine.separable_test.SeparablePairTest`
        (closed form fused with verification) for a separable family, a
        backend that decides by that closed form (``closed_form = True``) and
        ``"margin"`` verification; :class:`~sosbox.engine.pair_test.PairTest`
        otherwise.
    """

    def __init__(
        self,
        family: FamilyTemplate,
        parameters: FloatArray,
        backend: Backend,
        settings: Settings,
    ) -> None:
        self.resolution = Resolution.of(settings, family.dim, family.name)
        self.family = family
        self.N = parameters.shape[0]
        self.settings = settings
        self.call = BackendCall(backend, family.dim, settings)
        self.budget = settings.budget(self.N)
        self.stats = SearchStats()
        verify: VerifyMode = "exact" if settings.verify == "exact" else "margin"
        self.test_pairs: PairTest | SeparablePairTest
        if family.separable and verify == "margin" and getattr(backend, "closed_form", False):
            self.test_pairs = SeparablePairTest(family, parameters, self.stats)
        else:
            self.test_pairs = PairTest(family, parameters, self.call.decide, verify, self.stats)
        self.chunks = measurement_chunks(self.N)

    def survives(self, counts: NDArray[np.int64]) -> BoolArray:
        """Which boxes are within the budget (at most ``b`` certified outliers)."""
        return np.asarray(counts <= self.budget, dtype=bool)

    def proven_inside(self, state: StateArray) -> BoolArray:
        """Which boxes have at least ``N - b`` measurements proven to hold on them (``IN``).

        At most ``b`` measurements can then be violated at any point of the
        box: it lies in the consistent set whole.
        """
        held = np.count_nonzero(state == MeasurementState.IN, axis=1)
        return np.asarray(held >= self.N - self.budget, dtype=bool)

    def reserve(self, boxes: int) -> None:
        """The ``max_boxes`` guard: raise :class:`StopSearch` unless ``boxes`` more fit."""
        if self.stats.boxes_evaluated + boxes > self.settings.max_boxes:
            raise StopSearch("max_boxes")

    def evaluate(self, lo: FloatArray, hi: FloatArray, state: StateArray) -> Frontier:
        """Test the pending pairs of boxes ``[lo, hi]`` until each box is decided.

        ``state`` (``(M, N)``, the inherited states) is updated in place and
        becomes the returned frontier's.
        """
        self.stats.boxes_evaluated += lo.shape[0]
        self.stats.inherited += int(np.count_nonzero(state))
        counts = np.count_nonzero(state == MeasurementState.OUT, axis=1).astype(np.int64)
        for chunk in self.chunks:
            alive = np.flatnonzero(self.survives(counts))
            if alive.size == 0:
                break
            todo_box, todo_meas = np.nonzero(
                state[np.ix_(alive, chunk)] == MeasurementState.PENDING
            )
            boxes, meas = alive[todo_box], chunk[todo_meas]
            for start in range(0, boxes.size, MAX_PAIRS):
                b = boxes[start : start + MAX_PAIRS]
                j = meas[start : start + MAX_PAIRS]
                out, into = self.test_pairs(lo[b], hi[b], j)
                state[b[out], j[out]] = MeasurementState.OUT
                state[b[into], j[into]] = MeasurementState.IN
                counts += np.bincount(b[out], minlength=counts.size)
                self.call.check_time()
        return Frontier(lo, hi, state, counts)

    def close(self) -> None:
        """Release the backend's worker thread (if any)."""
        self.call.close()
