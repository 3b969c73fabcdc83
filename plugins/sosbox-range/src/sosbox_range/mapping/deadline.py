"""One beacon's time budget carried through its phases, and its cap on boxes per search."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from sosbox.plugin_api import Settings

__all__ = ["MAX_PASS_BOXES", "Deadline", "capped", "explosion_hint"]


#: Boxes one pass may evaluate when ``max_boxes`` is left at its default: a
#: paving that grows past it (a band wide for the scene, a tiny ``min_size``)
#: is stopped in seconds, not after minutes.  Plaza1's passes evaluate 10-30 000.
MAX_PASS_BOXES = 250_000


@dataclass(frozen=True)
class Deadline:
    """The end of a beacon's ``time_budget`` on :func:`time.perf_counter` (None: no limit)."""

    end: float | None

    @classmethod
    def start(cls, settings: Settings) -> Deadline:
        """The deadline ``settings.time_budget`` seconds from now."""
        budget = settings.time_budget
        return cls(None if budget is None else time.perf_counter() + budget)

    def left(self) -> float | None:
        """Seconds left (None: no limit; ``<= 0``: none left)."""
        return None if self.end is None else self.end - time.perf_counter()

    @property
    def passed(self) -> bool:
        """Whether no time is left."""
        left = self.left()
        return left is not None and left <= 0.0

    def bound(self, settings: Settings) -> Settings:
        """``settings`` with ``time_budget`` the time left (call only while time is left)."""
        left = self.left()
        return settings if left is None else replace(settings, time_budget=max(left, 1e-3))


def capped(settings: Settings, cap: int | None = None) -> tuple[Settings, bool]:
    """``settings`` with ``max_boxes <= cap`` unless ``max_boxes`` was set; whether it capped.

    ``cap`` None: :data:`MAX_PASS_BOXES`.
    """
    cap = MAX_PASS_BOXES if cap is None else cap
    if settings.max_boxes != Settings().max_boxes or settings.max_boxes <= cap:
        return settings, False
    return replace(settings, max_boxes=cap), True


def explosion_hint(error_bound: float, min_size: float) -> str:
    """The message of a pass stopped by :data:`MAX_PASS_BOXES`."""
    cap = MAX_PASS_BOXES
    return (
        f"stopped after {cap} boxes: the paving would explode; the band (--error-bound "
        f"{error_bound:g}) is wide for the scene or --min-size {min_size:g} is small; try a "
        "smaller --error-bound or a larger --min-size (or raise --max-boxes to search anyway)"
    )
