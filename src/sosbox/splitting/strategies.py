"""Built-in split strategies, vectorised over boxes.

A strategy maps ``(M, n)`` corner arrays to ``(M, C, n)`` children whose union
is each parent box (a strategy that does not cover its parent would make the
search unsound, so third-party strategies must cover too).

A strategy may also offer ``split_axes(lo, hi, axes, scale)``: the same, cut
only on the axes where ``axes`` (``(n,)`` bool, at least one true) holds, with
``scale`` (``(n,)``, positive) the widths against which "longest" is
measured.  The engine calls it to respect the per-axis resolution
(``min_width``); a strategy without it is called as ``split(lo, hi)``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray

SplitFunction = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
#: ``split_axes(lo, hi, axes, scale)``: children cut only on the axes where ``axes`` holds.
AxesSplitFunction = Callable[
    [FloatArray, FloatArray, NDArray[np.bool_], FloatArray], tuple[FloatArray, FloatArray]
]

__all__ = [
    "BUILTIN_STRATEGIES",
    "AxesSplitFunction",
    "SplitFunction",
    "SplitStrategy",
    "bisect_longest",
    "bisect_longest_axes",
    "grid_split",
    "offset_split",
    "offset_split_axes",
    "quad_split",
    "quad_split_axes",
]


@dataclass(frozen=True)
class SplitStrategy:
    """A named split function (what the plugin hook registers).

    ``split_axes`` is optional: the split restricted to some axes (see the
    module docstring); strategies without it are split on every axis they choose.
    """

    name: str
    split: SplitFunction
    description: str = ""
    split_axes: AxesSplitFunction | None = None


@cache
def _grid(cuts: tuple[float, ...], axes: tuple[bool, ...]) -> tuple[FloatArray, FloatArray]:
    """Relative corners of the grid cells cut at ``cuts`` on the axes where ``axes`` holds."""
    edges = [(0.0, *cuts, 1.0) if cut else (0.0, 1.0) for cut in axes]
    cells = list(itertools.product(*(range(len(e) - 1) for e in edges)))
    lo = np.array([[edges[k][i] for k, i in enumerate(cell)] for cell in cells])
    hi = np.array([[edges[k][i + 1] for k, i in enumerate(cell)] for cell in cells])
    return lo, hi


def grid_split(
    lo: FloatArray,
    hi: FloatArray,
    cuts: tuple[float, ...],
    axes: tuple[bool, ...] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Cut the axes where ``axes`` holds (default: all) at the relative positions ``cuts``.

    ``cuts`` lie in (0, 1), increasing; ``prod_k (len(cuts) + 1)`` children over
    the cut axes.
    """
    rel_lo, rel_hi = _grid(cuts, (True,) * lo.shape[-1] if axes is None else axes)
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


def quad_split_axes(
    lo: FloatArray, hi: FloatArray, axes: NDArray[np.bool_], scale: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``2^k`` children cut at the midpoint of each of the ``k`` axes where ``axes`` holds."""
    return grid_split(lo, hi, (0.5,), _flags(axes))


def offset_split(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``3^n`` children cut at 1/4 and 3/4 of every axis.

    The reference paper's second-pass division: a point lying on a midpoint cut
    of :func:`quad_split` lies strictly inside a middle child here.
    """
    return grid_split(lo, hi, (0.25, 0.75))


def offset_split_axes(
    lo: FloatArray, hi: FloatArray, axes: NDArray[np.bool_], scale: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``3^k`` children cut at 1/4 and 3/4 of each of the ``k`` axes where ``axes`` holds."""
    return grid_split(lo, hi, (0.25, 0.75), _flags(axes))


def bisect_longest(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two children halving the longest side (lowest axis index on ties)."""
    return _bisect(lo, hi, np.argmax(hi - lo, axis=-1))


def bisect_longest_axes(
    lo: FloatArray, hi: FloatArray, axes: NDArray[np.bool_], scale: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Two children halving, among the axes where ``axes`` holds, the largest ``width / scale``.

    Lowest axis index on ties.
    """
    relative = np.where(np.asarray(axes, dtype=bool), (hi - lo) / scale, -np.inf)
    return _bisect(lo, hi, np.argmax(relative, axis=-1))


def _bisect(
    lo: FloatArray, hi: FloatArray, axis: NDArray[np.intp]
) -> tuple[FloatArray, FloatArray]:
    """Two children of each box ``i``, halving it on ``axis[i]``."""
    rows = np.arange(lo.shape[0])
    mid = (lo[rows, axis] + hi[rows, axis]) * 0.5
    child_lo = np.repeat(lo[:, None, :], 2, axis=1)
    child_hi = np.repeat(hi[:, None, :], 2, axis=1)
    child_hi[rows, 0, axis] = mid
    child_lo[rows, 1, axis] = mid
    return child_lo, child_hi


def _flags(axes: NDArray[np.bool_]) -> tuple[bool, ...]:
    return tuple(bool(a) for a in np.asarray(axes).reshape(-1))


BUILTIN_STRATEGIES = (
    SplitStrategy(
        "quad", quad_split, "2^n children at the midpoint of every axis", quad_split_axes
    ),
    SplitStrategy(
        "bisect-longest",
        bisect_longest,
        "two children halving the longest side",
        bisect_longest_axes,
    ),
    SplitStrategy(
        "offset",
        offset_split,
        "3^n children cut at 1/4 and 3/4 (the paper's second-pass division)",
        offset_split_axes,
    ),
)
