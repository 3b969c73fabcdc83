"""What a backend answers for a batch of positivity problems."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray
from sosbox.errors import BackendError

__all__ = ["Decisions", "Status", "checked_decisions"]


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


_STATUS_VALUES = np.array([int(s) for s in Status], dtype=np.int64)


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


def checked_decisions(answer: object, count: int, n: int, who: str) -> Decisions:
    """A backend's answer to ``count`` problems in ``n`` unknowns, checked and copied.

    Parameters
    ----------
    answer
        What the backend's ``decide`` returned.
    count, n
        Number of problems sent and of unknowns.
    who
        Names the backend in the error message (``"backend 'name'"``).

    Returns
    -------
    Decisions
        Fresh ``int8`` statuses and ``float64`` multipliers.  Non-finite
        multipliers pass: certificate verification rejects them.

    Raises
    ------
    BackendError
        When an attribute is missing, of the wrong shape, not real-valued
        (object, complex, bool dtype), or a status is no :class:`Status` value
        or not of an integer dtype.
    """
    status = _array(answer, "status", (count,), "iu", who)
    valid = (status >= _STATUS_VALUES.min()) & (status <= _STATUS_VALUES.max())
    if not valid.all():
        bad = int(status[~valid][0])
        raise BackendError(f"{who} returned the status {bad}; valid: -1, 0, 1")
    return Decisions(
        status=status.astype(np.int8),
        sigma=_array(answer, "sigma", (count, n), "iuf", who).astype(np.float64),
        eps=_array(answer, "eps", (count,), "iuf", who).astype(np.float64),
    )


def _array(
    answer: object, field: str, shape: tuple[int, ...], kinds: str, who: str
) -> NDArray[Any]:
    """``answer.field`` as an array of ``shape`` whose dtype kind is in ``kinds``."""
    try:
        array = np.asarray(getattr(answer, field))
    except Exception as exc:  # no such attribute, a broken __array__, ragged nesting
        raise BackendError(
            f"{who} returned no usable {field} ({type(exc).__name__}: {exc})"
        ) from None
    if array.dtype.kind not in kinds:
        wanted = "integer" if kinds == "iu" else "real"
        raise BackendError(f"{who} returned {field} of dtype {array.dtype}; expected {wanted}")
    if array.shape != shape:
        raise BackendError(
            f"{who} returned {field} of shape {array.shape} for {shape[0]} problems; "
            f"expected {shape}"
        )
    return array
