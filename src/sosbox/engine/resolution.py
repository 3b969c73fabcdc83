"""When a box is resolved, and which of its axes may still be split.

With per-axis minimum widths ``w_k`` (``Settings.min_width``) the axes fall
in two groups: axes with a ``w_k``, and the *size axes* ``S`` (those without;
all axes by default).  For a box of widths ``d``:

* an axis with a ``w_k`` is *splittable* while ``d_k > w_k``;
* a size axis is splittable while ``size_S = prod_{k in S} d_k > min_size``;
* the box is *resolved* when no axis is splittable, that is when
  ``d_k <= w_k`` for every ``w_k`` and ``size_S <= min_size`` (true without
  size axes).

So ``min_size`` never multiplies widths of different units as long as the
axes of another unit have a ``w_k``.  Strategies that measure "longest" do it
relative to :attr:`Resolution.scale`: ``w_k``, and on the ``|S|`` size axes
``min_size ** (1 / |S|)`` (the side of a cube of size ``min_size``).

A resolution finer than the floating-point grid of the initial box is
refused before the search (:func:`check_resolution`): a box a few ulps wide
cannot be halved, so such a search would split until a guard stops it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray, box_sizes
from sosbox.core.settings import Settings
from sosbox.errors import ConfigError

__all__ = ["RESOLUTION_ULPS", "Resolution", "check_resolution", "finest_widths"]

BoolArray = NDArray[np.bool_]

#: The narrowest width a search may be asked to reach on an axis, in ulps of
#: the box on that axis (of its width, or of its corners when they are larger).
RESOLUTION_ULPS = 4


@dataclass(frozen=True)
class Resolution:
    """The resolution of one search.

    Attributes
    ----------
    min_size
        Limit on the size over the size axes.
    min_width
        ``(n,)`` minimum width per axis, NaN on the size axes.
    """

    min_size: float
    min_width: FloatArray

    @classmethod
    def of(cls, settings: Settings, dim: int, family: str = "") -> Resolution:
        """The resolution ``settings`` give a family of ``dim`` unknowns.

        Raises :class:`~sosbox.errors.ConfigError` when ``min_width`` has
        another length than ``dim``.
        """
        widths = settings.min_width
        if widths is None:
            widths = (None,) * dim
        elif len(widths) != dim:
            name = f" {family!r}" if family else ""
            raise ConfigError(
                f"min_width has {len(widths)} entries, family{name} has {dim} unknowns"
            )
        width = np.array([np.nan if w is None else w for w in widths], dtype=np.float64)
        return cls(float(settings.min_size), width)

    @property
    def size_axes(self) -> BoolArray:
        """``(n,)``: the axes without a minimum width."""
        return np.asarray(np.isnan(self.min_width), dtype=bool)

    @property
    def per_axis(self) -> bool:
        """Whether some axis has a minimum width."""
        return not bool(np.all(self.size_axes))

    @property
    def scale(self) -> FloatArray:
        """``(n,)`` widths "longest" is measured against (all ones without ``min_width``)."""
        size_axes = self.size_axes
        if not self.per_axis:
            return np.ones(size_axes.size)
        side = self.min_size ** (1.0 / max(int(size_axes.sum()), 1))
        return np.asarray(np.where(size_axes, side, self.min_width), dtype=np.float64)

    def sizes(self, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """``(M,)`` sizes over the size axes (products of those widths; 1 without any)."""
        if not self.per_axis:
            return box_sizes(lo, hi)
        size_axes = self.size_axes
        return box_sizes(lo[..., size_axes], hi[..., size_axes])

    def splittable(self, lo: FloatArray, hi: FloatArray) -> BoolArray:
        """``(M, n)``: which axes of each box are still above their resolution."""
        too_big = self.sizes(lo, hi) > self.min_size
        if not self.per_axis:
            return np.repeat(too_big[:, None], lo.shape[1], axis=1)
        size_axes = self.size_axes
        wide = (hi - lo) > np.where(size_axes, np.inf, self.min_width)
        return np.asarray(wide | (size_axes & too_big[:, None]), dtype=bool)

    def loose(self, lo: FloatArray, hi: FloatArray, factor: float) -> BoolArray:
        """``(n,)``: the axes on which the hull ``[lo, hi]`` exceeds ``factor`` x the resolution.

        The size axes when its size over them exceeds ``factor * min_size``;
        an axis with a ``w_k`` when its width exceeds ``factor * w_k``.
        """
        hull_lo, hull_hi = lo[None, :], hi[None, :]
        too_big = bool(self.sizes(hull_lo, hull_hi)[0] > factor * self.min_size)
        size_axes = self.size_axes
        if not self.per_axis:
            return np.full(size_axes.size, too_big)
        wide = (hi - lo) > factor * np.where(size_axes, np.inf, self.min_width)
        return np.asarray(wide | (size_axes & too_big), dtype=bool)


def finest_widths(lo: FloatArray, hi: FloatArray) -> FloatArray:
    """``(n,)``: :data:`RESOLUTION_ULPS` ulps of the box ``[lo, hi]`` on each axis.

    The ulp of the larger of the width and the corners' magnitude: no
    sub-box away from the origin is narrower than one ulp of its corners.
    """
    low, high = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    magnitude = np.maximum(np.abs(low), np.abs(high))
    ulp = np.maximum(np.spacing(high - low), np.spacing(magnitude))
    return np.asarray(RESOLUTION_ULPS * ulp, dtype=np.float64)


def check_resolution(
    settings: Settings,
    lo: FloatArray,
    hi: FloatArray,
    family: str = "",
    variables: Sequence[str] = (),
) -> None:
    """Refuse a ``min_size`` or ``min_width`` below the floating-point resolution of ``[lo, hi]``.

    The finest reachable box has the widths :func:`finest_widths`; a
    ``min_width`` below its axis's, or a ``min_size`` below that box's size
    over the size axes, would keep the search splitting boxes it cannot halve
    until a guard stops it.  Nothing is refused on an axis that is already
    resolved (its width at or below the ``min_width``).

    Raises
    ------
    ConfigError
        Naming the setting, the resolution and the least value to use; or a
        ``min_width`` of another length than the box's (``family`` named).
        An axis is named by its entry of ``variables`` too, when given.
    """
    low, high = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    resolution = Resolution.of(settings, low.shape[-1], family)
    finest = finest_widths(low, high)
    widths = high - low
    for k in map(int, np.flatnonzero(~resolution.size_axes)):
        w = float(resolution.min_width[k])
        if w < widths[k] and w < finest[k]:
            axis = f" (axis {variables[k]})" if k < len(variables) else ""
            raise ConfigError(
                f"min_width[{k}]{axis} {w:g} is below the floating-point resolution of the box: "
                f"its axis {k} (width {widths[k]:.4g}) cannot be split below {finest[k]:.3g} "
                f"({RESOLUTION_ULPS} ulps); use at least that"
            )
    axes = resolution.size_axes
    if not axes.any():
        return
    with np.errstate(over="ignore"):
        size, floor = float(np.prod(widths[axes])), float(np.prod(finest[axes]))
    if not np.isfinite(floor):
        return  # a box this large is too large for the search: check_scale names the data
    if resolution.min_size < size and resolution.min_size < floor:
        shown = " x ".join(f"{w:.4g}" for w in widths[axes])
        raise ConfigError(
            f"min_size {resolution.min_size:g} is below the floating-point resolution of the "
            f"box (widths {shown}): no box can be split below {RESOLUTION_ULPS} ulps per axis, "
            f"size {floor:.3g}, so the search would never finish; use at least that"
        )
