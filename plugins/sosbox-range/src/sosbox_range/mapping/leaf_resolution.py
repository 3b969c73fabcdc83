"""The search's resolution chosen from the band and the scene.

A leaf must be small against the band, or the band's edge is resolved no
better than a leaf: the leaf width is ``w = LEAF_FRACTION * E`` (``E / 10``)
and ``min_size = w^n`` (area in 2D, volume in 3D).  The scale ``s`` moves a
range ``r`` by ``ds r``, so its resolution is ``ds = LEAF_FRACTION * E /
r_max``: one ``s`` step moves the largest range by at most a leaf width.

Both are bounded so that a search cannot explode: ``min_size >= size(box) /
MAX_LEAVES`` (if the whole initial box were consistent, it would hold at
most ``MAX_LEAVES`` leaves) and ``ds >= width(s interval) / MAX_SCALE_STEPS``;
and ``ds <= width(s interval) / MIN_SCALE_STEPS`` so that ``s`` is split at all.
With ``E = 1`` on Plaza1 (``r_max`` about 80 m) this gives today's 0.01 m^2
and an ``s`` resolution of about 0.0012 (today 0.002).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import ConfigError

__all__ = [
    "LEAF_FRACTION",
    "MAX_LEAVES",
    "MAX_SCALE_STEPS",
    "MIN_SCALE_STEPS",
    "LeafResolution",
    "choose_resolution",
]

FloatArray = NDArray[np.float64]

#: Leaf width and scale step, as fractions of the band ``E``.
LEAF_FRACTION = 0.1
#: The initial position box holds at most this many leaves of ``min_size``.
MAX_LEAVES = 1_000_000
#: The scale interval holds at most this many steps of the scale resolution.
MAX_SCALE_STEPS = 4096
#: ... and at least this many.
MIN_SCALE_STEPS = 8


@dataclass(frozen=True)
class LeafResolution:
    """The chosen resolution and how.

    Attributes
    ----------
    min_size
        Leaf area (2D) or volume (3D) below which a box is not split.
    scale_resolution
        Width of ``s`` below which it is not split (None without a scale).
    leaf_width
        ``min_size^(1/n)``.
    how
        One sentence for the table footer and the JSON.
    """

    min_size: float
    scale_resolution: float | None
    leaf_width: float
    how: str

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``settings.chosen.resolution``)."""
        return {
            "min_size": self.min_size,
            "scale_resolution": self.scale_resolution,
            "leaf_width": self.leaf_width,
            "how": self.how,
        }


def choose_resolution(
    error_bound: float,
    ranges: FloatArray,
    box: tuple[Sequence[float], Sequence[float]],
    scale_interval: tuple[float, float] | None = None,
) -> LeafResolution:
    """``min_size`` and the scale resolution for band ``error_bound`` (see the module).

    ``box`` is the initial position box (its corners); ``ranges`` the beacon's
    (or the data set's) ranges, whose largest is the scene's size.

    Raises
    ------
    ConfigError
        A band that is not finite and > 0, or a box of zero or non-finite size.
    """
    e = float(error_bound)
    if not (math.isfinite(e) and e > 0):
        raise ConfigError(f"error bound must be finite and > 0 to choose a resolution, got {e!r}")
    lo, hi = (np.asarray(c, dtype=np.float64) for c in box)
    widths = hi - lo
    size = float(np.prod(widths))
    if not (np.all(np.isfinite(widths)) and size > 0):
        raise ConfigError(f"the initial box must have a finite size > 0, got widths {widths}")
    n = lo.size
    leaf = LEAF_FRACTION * e
    floor = size / MAX_LEAVES
    min_size = max(leaf**n, floor)
    unit = "m^2" if n == 2 else "m^3"
    if min_size == floor:
        how = (
            f"min_size {min_size:.3g} {unit}: the initial box / {MAX_LEAVES:g} leaves "
            f"(a leaf of E/{1 / LEAF_FRACTION:g} = {leaf:.3g} m would be finer)"
        )
    else:
        how = f"min_size {min_size:.3g} {unit}: a leaf of E/{1 / LEAF_FRACTION:g} = {leaf:.3g} m"
    s_res: float | None = None
    if scale_interval is not None:
        s_width = float(scale_interval[1]) - float(scale_interval[0])
        r_max = float(np.max(np.asarray(ranges, dtype=np.float64)))
        wanted = leaf / r_max if r_max > 0 else s_width
        s_res = min(max(wanted, s_width / MAX_SCALE_STEPS), s_width / MIN_SCALE_STEPS)
        how += f"; s resolution {s_res:.3g}"
        if s_res == wanted:
            how += f": E/{1 / LEAF_FRACTION:g} over the largest range {r_max:.3g}"
        else:
            bound = MAX_SCALE_STEPS if s_res > wanted else MIN_SCALE_STEPS
            how += f": the s interval / {bound} (E/{1 / LEAF_FRACTION:g} / r_max = {wanted:.3g})"
    return LeafResolution(min_size, s_res, min_size ** (1 / n), how)
