"""What a backend answers for a batch of positivity problems."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray

__all__ = ["Decisions", "Status"]


class Status(IntEnum):
    """Outcome of one positivity problem ``p > 0 on [-1, 1]^n``.

    ``INCONSISTENT`` comes with multipliers; it becomes a pruning verdict only
    after the core has verified them.  ``NO_CERTIFICATE`` means the backend
    proved (closed form) or found (solver optimum <= 0) that none exists;
    ``UNDECIDED`` covers failed, inaccurate or timed-out solves.
    """

    UNDECIDED = -1
    NO_CERTIFICATE = 0
    INCONSISTENT = 1


@dataclass
class Decisions:
    """Per-problem answers of a backend.

    Attributes
    ----------
    status
        ``(K,)`` int8 array of :class:`Status` values.
    sigma
        ``(K, n)`` multipliers of the membership functions ``1 - u_j^2``
        (meaningful where ``status == INCONSISTENT``).
    eps
        ``(K,)`` positivity margins ``eps > 0`` (same).
    """

    status: NDArray[np.int8]
    sigma: FloatArray
    eps: FloatArray

    @classmethod
    def empty(cls, count: int, n: int, status: Status = Status.UNDECIDED) -> Decisions:
        """All problems with ``status`` and zero multipliers."""
        return cls(
            status=np.full(count, int(status), dtype=np.int8),
            sigma=np.zeros((count, n)),
            eps=np.zeros(count),
        )

    def __len__(self) -> int:
        return int(self.status.shape[0])
