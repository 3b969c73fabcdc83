"""What one search shares across its levels, and box evaluation.

:meth:`SearchContext.evaluate` settles a batch of boxes:

* **Inheritance.**  Boxes arrive with what their parent settled
  (:class:`~sosbox.engine.frontier.OpenSets`: the ``OUT`` count and the open
  measurements); settled pairs are not tested again (``stats.inherited``),
  and ``OUT`` ones already count.
* **Chunks and early exit.**  Open measurements are tested chunk by chunk
  (:func:`~sosbox.engine.frontier.measurement_chunks`: 8, 16, 32, ...).  Before
  each chunk, boxes with more than ``b`` certified outliers are dropped from
  testing: they are pruned whatever the remaining measurements say.  So every
  measurement of a surviving box was tested or inherited and its count is
  exact; a pruned box's count is only a lower bound.
* **Batches.**  All open pairs of a chunk go to
  :class:`~sosbox.engine.pair_test.PairTest` together,
  at most :data:`MAX_PAIRS` per call; the deadline is checked after each.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox.backends.base import Backend, decides_by_closed_form
from sosbox.core.box import FloatArray
from sosbox.core.certificate import VerifyMode
from sosbox.core.settings import Settings
from sosbox.core.template import FamilyTemplate
from sosbox.engine.backend_call import BackendCall, StopSearch
from sosbox.engine.frontier import BoolArray, Frontier, MeasurementOrder, OpenSets
from sosbox.engine.pair_test import PairTest
from sosbox.engine.resolution import Resolution
from sosbox.engine.result import SearchStats, StopReason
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
    max_boxes
        The ``max_boxes`` guard: ``settings.max_boxes``, or a subtree's
        share of it (:mod:`~sosbox.engine.subtree`).
    resolution
        When a box is resolved and which axes may be split
        (:class:`~sosbox.engine.resolution.Resolution`).
    test_pairs
        The per-pair test: :class:`~sosbox.engine.separable_test.SeparablePairTest`
        (closed form fused with verification) for a separable family, a
        backend that declares it decides by that closed form
        (:func:`~sosbox.backends.base.decides_by_closed_form`) and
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
        self.max_boxes = settings.max_boxes
        self.call = BackendCall(backend, family.dim, settings)
        self.budget = settings.budget(self.N)
        self.stats = SearchStats()
        verify: VerifyMode = "exact" if settings.verify == "exact" else "margin"
        self.test_pairs: PairTest | SeparablePairTest
        if family.separable and verify == "margin" and decides_by_closed_form(backend):
            self.test_pairs = SeparablePairTest(family, parameters, self.stats)
        else:
            self.test_pairs = PairTest(family, parameters, self.call.decide, verify, self.stats)
        self.order = MeasurementOrder.of(self.N, self.budget)

    def survives(self, counts: NDArray[np.int64]) -> BoolArray:
        """Which boxes are within the budget (at most ``b`` certified outliers)."""
        return np.asarray(counts <= self.budget, dtype=bool)

    def proven_inside(self, open_sets: OpenSets) -> BoolArray:
        """Which boxes have at least ``N - b`` measurements proven to hold on them (``IN``).

        At most ``b`` measurements can then be violated at any point of the
        box: it lies in the consistent set whole.  (Valid for evaluated boxes
        that survive: every measurement of theirs was tested or inherited.)
        """
        return np.asarray(open_sets.held >= self.N - self.budget, dtype=bool)

    def reserve(self, boxes: int) -> None:
        """The ``max_boxes`` guard: raise :class:`StopSearch` unless ``boxes`` more fit."""
        if self.stats.boxes_evaluated + boxes > self.max_boxes:
            raise StopSearch(StopReason.MAX_BOXES)

    def evaluate(self, lo: FloatArray, hi: FloatArray, known: OpenSets) -> Frontier:
        """Test the open pairs of boxes ``[lo, hi]`` until each box is decided.

        ``known`` holds what the boxes inherited (their parents' ``OUT``
        counts and open measurements); the returned frontier holds what is
        known after the tests.  Per chunk, the open measurements of a box are
        one run of its row (ranks are sorted), found by binary search.
        """
        M, N = lo.shape[0], self.N
        self.stats.boxes_evaluated += M
        self.stats.inherited += M * N - int(known.ranks.size)
        counts = known.counts.copy()
        box_of = known.box_of_entries()
        keys = box_of * N + known.ranks
        settled = np.zeros(keys.size, dtype=bool)
        for start, stop in self.order.chunks():
            alive = np.flatnonzero(self.survives(counts))
            if alive.size == 0:
                break
            first = np.searchsorted(keys, alive * N + start)
            runs = np.searchsorted(keys, alive * N + stop) - first
            total = int(runs.sum())
            run_starts = np.cumsum(runs) - runs
            entries = np.repeat(first - run_starts, runs) + np.arange(total, dtype=np.int64)
            for begin in range(0, total, MAX_PAIRS):
                e = entries[begin : begin + MAX_PAIRS]
                b = box_of[e]
                j = self.order.measurement[known.ranks[e]]
                out, into = self.test_pairs.indexed(lo, hi, b, j)
                settled[e[out | into]] = True
                counts += np.bincount(b[out], minlength=M)
                self.call.check_time()
        keep = ~settled
        opened = OpenSets.from_rows(box_of[keep], known.ranks[keep], counts, N)
        return Frontier(lo, hi, opened)

    def close(self) -> None:
        """Release the backend's worker thread (if any)."""
        self.call.close()
