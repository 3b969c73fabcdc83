"""Axis-aligned boxes and their validation."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox.errors import ConfigError

FloatArray = NDArray[np.float64]

__all__ = ["Box", "FloatArray", "box_sizes"]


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
        p = np.asarray(point, float)
        return bool(
            np.all(p >= np.asarray(self.lo) - tol) and np.all(p <= np.asarray(self.hi) + tol)
        )


def box_sizes(lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Sizes (products of widths) of boxes stored row-wise in ``lo`` and ``hi``."""
    return np.asarray(np.prod(hi - lo, axis=-1), dtype=np.float64)
