"""Searching far from the origin: move the data near zero exactly, move the boxes back outward.

Certificates are verified with a rounding margin that grows with the squared
coordinates, so far from the origin (UTM ~5e5 m, ECEF ~6e6 m) almost every
test would be undecided.  A search in local coordinates ``x - o`` keeps the
numbers small.  It proves the same thing only if

* the measurements move exactly: every parameter that is a coordinate of axis
  ``a`` becomes ``theta - o_a`` without rounding (:func:`exact_origin` picks
  such an ``o``, :func:`shift_parameters` applies it), the others (ranges,
  error bounds) do not change under translation;
* the boxes move back without losing a point: ``[lo, hi] + o`` rounded outward
  (:func:`shift_outward`).

Which parameter columns are coordinates of which axis is the family's
knowledge; the caller passes it as ``axes``: one entry per parameter column,
the axis index or None for a translation-invariant parameter.  For a 2D range
family with parameters ``(px, py, r)``: ``axes = (0, 1, None)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sosbox.core.box import FloatArray

__all__ = ["Recentred", "exact_origin", "recentre", "shift_outward", "shift_parameters"]

#: Parameter column -> axis it is a coordinate of (None: unchanged by a translation).
Axes = Sequence[int | None]


def _columns(parameters: Any, axes: Axes, dim: int) -> tuple[FloatArray, list[int], list[int]]:
    """The ``(N, p)`` parameters, the coordinate columns and the axis of each."""
    theta = np.atleast_2d(np.asarray(parameters, dtype=np.float64))
    if len(axes) != theta.shape[1]:
        raise ValueError(f"axes has {len(axes)} entries, the parameters {theta.shape[1]} columns")
    cols = [j for j, a in enumerate(axes) if a is not None]
    which = [int(a) for a in axes if a is not None]
    if any(not 0 <= a < dim for a in which):
        raise ValueError(f"axes {tuple(axes)} name an axis outside 0..{dim - 1}")
    return theta, cols, which


def _exactly_moved(values: FloatArray, offset: FloatArray) -> bool:
    """Whether ``values - offset`` is exact everywhere (Knuth's error-free TwoSum)."""
    moved = values - offset
    part = moved - values
    error = (values - (moved - part)) + (-offset - part)
    return not np.any(error)


def exact_origin(parameters: Any, axes: Axes, lo: Any, hi: Any) -> FloatArray:
    """An origin ``o`` near the centre of ``[lo, hi]`` that moves every coordinate exactly.

    ``o`` is the centre rounded to a multiple of ``u``, the largest ulp of the
    coordinate parameters, so typically ``theta - o_a`` is a float; it is
    returned only if that holds for every coordinate (checked with TwoSum).
    Otherwise (coordinates spanning many orders of magnitude, no coordinate
    parameter, a non-finite centre) the origin is zero: no move.
    """
    centre = (np.asarray(lo, dtype=np.float64) + np.asarray(hi, dtype=np.float64)) / 2
    zero = np.zeros_like(centre)
    theta, cols, which = _columns(parameters, axes, centre.shape[0])
    coords = theta[:, cols]
    unit = float(np.max(np.spacing(np.abs(coords)))) if coords.size else 0.0
    if not unit > 0.0 or not np.all(np.isfinite(centre)):
        return zero
    origin = np.round(centre / unit) * unit
    return origin if _exactly_moved(coords, origin[which]) else zero


def shift_parameters(parameters: Any, axes: Axes, origin: Any) -> FloatArray:
    """The parameters in coordinates ``x - origin``: coordinate columns minus ``origin_a``.

    Exact when ``origin`` comes from :func:`exact_origin`; the other columns
    are copied unchanged.
    """
    o = np.asarray(origin, dtype=np.float64)
    theta, cols, which = _columns(parameters, axes, o.shape[0])
    moved = theta.copy()
    moved[:, cols] = theta[:, cols] - o[which]
    return moved


def shift_outward(lo: Any, hi: Any, offset: Any) -> tuple[FloatArray, FloatArray]:
    """``[lo, hi] + offset`` rounded outward by one ulp, so the moved box loses no point.

    ``fl(lo + o)`` is within half an ulp of ``lo + o``, so one step down
    (``nextafter``) is ``<=`` the exact sum; likewise up for ``hi``.  A zero
    offset returns the corners unchanged.  Works on single corners ``(n,)``
    and on stacks ``(M, n)``; compatible with
    :meth:`~sosbox.engine.result.SearchResult.translated` (a non-zero offset
    gives the same corners).
    """
    low = np.asarray(lo, dtype=np.float64)
    high = np.asarray(hi, dtype=np.float64)
    o = np.asarray(offset, dtype=np.float64)
    if not np.any(o):
        return low, high
    return np.nextafter(low + o, -np.inf), np.nextafter(high + o, np.inf)


@dataclass(frozen=True)
class Recentred:
    """A search problem moved to local coordinates ``x - origin``.

    ``parameters`` and ``[lo, hi]`` are to be searched; :meth:`back` moves a
    box found there back to the original coordinates (pass ``origin`` to
    :meth:`~sosbox.engine.result.SearchResult.translated` for a whole result).
    """

    origin: FloatArray
    parameters: FloatArray
    lo: FloatArray
    hi: FloatArray

    @property
    def moved(self) -> bool:
        """Whether the origin is not zero (otherwise nothing was moved)."""
        return bool(np.any(self.origin))

    def back(self, lo: Any, hi: Any) -> tuple[FloatArray, FloatArray]:
        """Local corners ``[lo, hi]`` in the original coordinates, rounded outward."""
        return shift_outward(lo, hi, self.origin)


def recentre(parameters: Any, axes: Axes, lo: Any, hi: Any) -> Recentred:
    """Move the measurements and the initial box ``[lo, hi]`` near the origin, exactly.

    The origin is :func:`exact_origin`; the box is ``[lo, hi] - origin``
    rounded outward, so it still holds every point of the original box.
    """
    origin = exact_origin(parameters, axes, lo, hi)
    local_lo, local_hi = shift_outward(lo, hi, -origin)
    return Recentred(origin, shift_parameters(parameters, axes, origin), local_lo, local_hi)
