"""Axis-aligned boxes, their validation, and which points lie in them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.errors import ConfigError

FloatArray = NDArray[np.float64]

__all__ = ["Box", "FloatArray", "box_sizes", "points_in_boxes"]


@dataclass(frozen=True)
class Box:
    """A closed box ``[lo_1, hi_1] x ... x [lo_n, hi_n]``.

    Parameters
    ----------
    lo, hi
        Lower and upper corners; every ``hi_j - lo_j`` must be finite and > 0.
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.lo) != len(self.hi) or not self.lo:
            raise ConfigError(
                f"box corners must have the same non-zero length, got {len(self.lo)} and "
                f"{len(self.hi)}"
            )
        lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ConfigError(f"box corners must be finite, got lo={self.lo} hi={self.hi}")
        if np.any(hi <= lo):
            axis = int(np.argmax(hi <= lo))
            raise ConfigError(
                f"box is empty or inverted on axis {axis}: lo={lo[axis]:g} >= hi={hi[axis]:g}"
            )

    @classmethod
    def from_bounds(cls, lo: Sequence[float], hi: Sequence[float]) -> Box:
        """Build a box from two corner sequences (validated)."""
        return cls(tuple(float(v) for v in lo), tuple(float(v) for v in hi))

    @property
    def dim(self) -> int:
        """Number of axes."""
        return len(self.lo)

    @property
    def size(self) -> float:
        """Product of the widths (area in 2D, volume in 3D)."""
        return float(np.prod(np.subtract(self.hi, self.lo)))

    @property
    def centre(self) -> tuple[float, ...]:
        """Midpoint of the box."""
        return tuple((a + b) / 2 for a, b in zip(self.lo, self.hi, strict=True))

    def contains(self, point: Sequence[float], tol: float = 0.0) -> bool:
        """Whether ``point`` lies in the box enlarged by ``tol`` on every side."""
        return bool(points_in_boxes(point, self.lo, self.hi, tol))


def box_sizes(lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Sizes (products of widths) of boxes stored row-wise in ``lo`` and ``hi``."""
    return np.asarray(np.prod(hi - lo, axis=-1), dtype=np.float64)


def points_in_boxes(points: Any, lo: Any, hi: Any, tol: float = 0.0) -> NDArray[np.bool_]:
    """Which points lie in which closed boxes enlarged by ``tol``.

    Point ``p`` is in box ``k`` when ``lo_kj - tol <= p_j <= hi_kj + tol`` on
    every axis ``j`` (a NaN coordinate is in no box).

    Parameters
    ----------
    points
        One point ``(n,)`` or ``P`` points ``(P, n)``.
    lo, hi
        Corners of one box ``(n,)`` or of ``M`` boxes ``(M, n)``.
    tol
        Enlargement on every side (``0``: the boxes themselves).

    Returns
    -------
    ndarray of bool
        ``(P, M)`` for many points and boxes; an axis is dropped where a single
        point or a single box was given (0-d for one of each).
    """
    p = np.asarray(points, dtype=np.float64)
    low = np.asarray(lo, dtype=np.float64)
    high = np.asarray(hi, dtype=np.float64)
    if low.shape != high.shape or low.ndim not in (1, 2) or p.ndim not in (1, 2):
        raise ValueError(
            f"points must be (n,) or (P, n) and corners (n,) or (M, n) of one shape, got "
            f"{p.shape}, {low.shape} and {high.shape}"
        )
    if p.shape[-1] != low.shape[-1]:
        raise ValueError(f"points have {p.shape[-1]} coordinates, the boxes {low.shape[-1]} axes")
    pts = np.atleast_2d(p)[:, None, :]
    within = (np.atleast_2d(low)[None] - tol <= pts) & (pts <= np.atleast_2d(high)[None] + tol)
    inside: NDArray[np.bool_] = np.all(within, axis=-1)
    if low.ndim == 1:
        inside = inside[:, 0]
    return inside[0, ...] if p.ndim == 1 else inside
