"""What a search reports after each level: the hook of in-search progress.

The engine prints nothing and knows no terminal: it calls an optional
``progress(report)`` once per level of the level loop
(:func:`~sosbox.engine.levels.run_levels`) with a :class:`LevelReport`.
A command line draws a bar or logs a line from it; a script may keep the
reports.  The report is built from counters the search keeps anyway, and the
leaves settled since the previous level are counted once, so a level costs
``O(new leaves)`` more with a callback and nothing without one.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sosbox.engine.leaves import LEAF_KINDS, LeafSet
from sosbox.engine.result import SearchStats

__all__ = ["LevelReport", "LevelTally", "ProgressCallback"]


@dataclass(frozen=True)
class LevelReport:
    """The state of one search after a level of branch and prune.

    Attributes
    ----------
    level
        Levels done (1 for the root box's level).
    alive
        Boxes open for the next level (0 after the last one).
    leaves
        Leaves settled so far, by kind name (:data:`~sosbox.engine.leaves.LEAF_KINDS`,
        every kind present).  The tightening pass after the last level is not
        reported, so the result's leaves may differ from the last report's.
    boxes, tests, solves
        Boxes evaluated, (box, measurement) pairs tested and backend solves so
        far (:class:`~sosbox.engine.result.SearchStats`).
    elapsed
        Seconds since the level loop started.
    """

    level: int
    alive: int
    leaves: Mapping[str, int]
    boxes: int
    tests: int
    solves: int
    elapsed: float

    @property
    def settled(self) -> int:
        """Leaves settled so far, all kinds."""
        return sum(self.leaves.values())

    def describe(self) -> str:
        """One line, e.g. ``level 7: 120 alive, 36 leaves (30 resolved, 6 dead end), ...``."""
        kinds = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in self.leaves.items() if n)
        settled = f"{self.settled} leaves" + (f" ({kinds})" if kinds else "")
        return (
            f"level {self.level}: {self.alive} alive, {settled}, {self.boxes} boxes, "
            f"{self.tests} tests, {self.solves} solves, {self.elapsed:.2f} s"
        )


#: ``callback(report)``, called once per level.
ProgressCallback = Callable[[LevelReport], None]


class LevelTally:
    """Counts the leaves of the level loop by kind and sends each level's report.

    Parameters
    ----------
    callback
        Receives one :class:`LevelReport` per :meth:`report`.
    stats
        The search's counters (read, never written).
    """

    def __init__(self, callback: ProgressCallback, stats: SearchStats) -> None:
        self._callback = callback
        self._stats = stats
        self._started = time.perf_counter()
        self._counts = np.zeros(len(LEAF_KINDS), dtype=np.int64)
        self._seen = 0

    def report(self, leaves: Sequence[LeafSet], alive: int) -> None:
        """Send the report of the level just done.

        ``leaves`` is the loop's list of leaf sets so far (only the sets
        appended since the last call are counted); ``alive`` the boxes open
        for the next level.
        """
        for new in leaves[self._seen :]:
            self._counts += np.bincount(new.kind, minlength=len(LEAF_KINDS))[: len(LEAF_KINDS)]
        self._seen = len(leaves)
        stats = self._stats
        self._callback(
            LevelReport(
                level=stats.levels,
                alive=alive,
                leaves=dict(zip(LEAF_KINDS, map(int, self._counts), strict=True)),
                boxes=stats.boxes_evaluated,
                tests=stats.tests,
                solves=stats.solves,
                elapsed=time.perf_counter() - self._started,
            )
        )
