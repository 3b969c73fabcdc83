"""Built-in split strategies, vectorised over boxes.

A strategy maps ``(M, n)`` corner arrays to ``(M, C, n)`` children whose union
is each parent box (a strategy that does not cover its parent would make the
search unsound, so third-party strategies must cover too).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np

from sosbox.core.box import FloatArray

SplitFunction = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]

__all__ = [
    "BUILTIN_STRATEGIES",
    "SplitFunction",
    "SplitStrategy",
    "bisect_longest",
    "grid_split",
    "offset_split",
    "quad_split",
]


@dataclass(frozen=True)
class SplitStrategy:
    """A named split function (what the plugin hook registers)."""

    name: str
    split: SplitFunction
    description: str = ""


@cache
def _grid(cuts: tuple[float, ...], n: int) -> tuple[FloatArray, FloatArray]:
    """Relative corners of the grid cells cut at ``cuts`` on every axis."""
    edges = (0.0, *cuts, 1.0)
    cells = list(itertools.product(range(len(edges) - 1), repeat=n))
    lo = np.array([[edges[i] for i in cell] for cell in cells])
    hi = np.array([[edges[i + 1] for i in cell] for cell in cells])
    return lo, hi


def grid_split(
    lo: FloatArray, hi: FloatArray, cuts: tuple[float, ...]
) -> tuple[FloatArray, FloatArray]:
    """Cut every axis at the relative positions ``cuts`` (in (0, 1), increasing)."""
    rel_lo, rel_hi = _grid(cuts, lo.shape[-1])
    width = (hi - lo)[:, None, :]
    child_lo = lo[:, None, :] + width * rel_lo[None]
    child_hi = lo[:, None, :] + width * rel_hi[None]
    # Outer faces are copied, not recomputed, so that children cover the parent exactly.
    child_lo = np.where(rel_lo[None] == 0.0, lo[:, None, :], child_lo)
    child_hi = np.where(rel_hi[None] == 1.0, hi[:, None, :], child_hi)
    return child_lo, child_hi


def quad_split(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``2^n`` children cut at the midpoint of every axis (a quadtree in 2D)."""
    return grid_split(lo, hi, (0.5,))


def offset_split(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``3^n`` children cut at 1/4 and 3/4 of every axis.

    The reference paper's second-pass division: a point lying on a midpoint cut
    of :func:`quad_split` lies strictly inside a middle child here.
    """
    return grid_split(lo, hi, (0.25, 0.75))


def bisect_longest(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two children halving the longest side (lowest axis index on ties)."""
    axis = np.argmax(hi - lo, axis=-1)
    rows = np.arange(lo.shape[0])
    mid = (lo[rows, axis] + hi[rows, axis]) * 0.5
    child_lo = np.repeat(lo[:, None, :], 2, axis=1)
    child_hi = np.repeat(hi[:, None, :], 2, axis=1)
    child_hi[rows, 0, axis] = mid
    child_lo[rows, 1, axis] = mid
    return child_lo, child_hi


BUILTIN_STRATEGIES = (
    SplitStrategy("quad", quad_split, "2^n children at the midpoint of every axis"),
    SplitStrategy("bisect-longest", bisect_longest, "two children halving the longest side"),
    SplitStrategy(
        "offset", offset_split, "3^n children cut at 1/4 and 3/4 (the paper's second-pass division)"
    ),
)
