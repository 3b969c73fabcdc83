"""The epochs of ``sosbox locate``: the ranges of a time window, tied to one time by a motion bound.

No data set has enough beacons at one time stamp to fix a position, so the
position at an epoch ``t0`` is constrained by every range of the window
``|t - t0| <= W``: the range ``r`` to a beacon known to lie within ``h`` of the
point ``p`` (``h = 0`` for a surveyed beacon, the half diagonal of its box for
a mapped one) bounds the robot's position at ``t0`` by

    s r - (E + m(t0, t) + h) <= |x(t0) - p| <= s r + (E + m(t0, t) + h),

``m`` the motion bound (:mod:`sosbox_range.localization.motion`): a range with
the band ``E`` widened by its *slack* ``m + h``.  An unknown scale ``s`` in
``[s_lo, s_hi]`` is folded in the same way: ``|s r - d| <= e`` for some such
``s`` implies ``|c r - d| <= e + w r`` with ``c`` the interval's middle and
``w`` its half-width, so the epoch holds the range ``c r`` with the slack
``m + h + w r`` (rounded up) and the search stays two- or three-dimensional.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError
from sosbox_range.localization.motion import MotionBound

__all__ = ["Anchor", "Epoch", "anchored_ranges", "epoch_times", "epochs_of"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Anchor:
    """A beacon the robot ranges to: within ``radius`` of ``centre`` (0: surveyed)."""

    centre: tuple[float, ...]
    radius: float = 0.0


@dataclass(frozen=True)
class Epoch:
    """The ranges constraining the position at ``t``: beacon ``centres``, ``ranges``, ``slack``."""

    t: float
    beacon_ids: tuple[str, ...]
    centres: FloatArray
    ranges: FloatArray
    slack: FloatArray
    times: FloatArray

    def __len__(self) -> int:
        return int(self.ranges.size)


def epoch_times(times: FloatArray, every: float | None) -> FloatArray:
    """Every distinct range time (``every`` None), or a grid of step ``every`` over their span."""
    t = np.asarray(times, dtype=np.float64)
    if every is None:
        return np.unique(t)
    if not np.isfinite(every) or every <= 0:
        raise DataError(f"--every must be a number > 0, got {every!r}")
    grid = np.arange(t[0], t[-1] + every / 2, every)
    return np.asarray(grid[grid <= t[-1]], dtype=np.float64)


def _folded(
    ranges: FloatArray, radii: FloatArray, scale: tuple[float, float] | None
) -> tuple[FloatArray, FloatArray]:
    """The ranges ``c r`` and the slack ``h + w r`` of the scale interval's fold, rounded up."""
    if scale is None:
        return ranges, radii
    lo, hi = scale
    middle, half = (lo + hi) / 2, (hi - lo) / 2
    scaled = ranges * middle
    # |c r - fl(c r)| and the rounding of w r and of the sum: a few ulps of the largest term.
    margin = 4 * np.spacing(np.maximum(ranges * hi, 1.0))
    return scaled, np.nextafter(radii + ranges * half + margin, np.inf)


def anchored_ranges(
    times: FloatArray,
    beacon_ids: Sequence[str],
    ranges: FloatArray,
    anchors: Mapping[str, Anchor],
    scale: tuple[float, float] | None = None,
) -> tuple[FloatArray, list[str], FloatArray, FloatArray, FloatArray]:
    """The ranges to known anchors in time order: ``(t, ids, c r, centres, slack h + w r)``."""
    t = np.asarray(times, dtype=np.float64)
    r = np.asarray(ranges, dtype=np.float64)
    known = np.array([b in anchors for b in beacon_ids], dtype=bool)
    t, r = t[known], r[known]
    ids = [b for b, k in zip(beacon_ids, known, strict=True) if k]
    if not ids:
        raise DataError("no range is to a beacon of --beacons: nothing to locate against")
    centres = np.array([anchors[b].centre for b in ids], dtype=np.float64)
    radii = np.array([anchors[b].radius for b in ids], dtype=np.float64)
    order = np.argsort(t, kind="stable")
    t, r, centres, radii = t[order], r[order], centres[order], radii[order]
    r, radii = _folded(r, radii, scale)
    return t, [ids[k] for k in order], r, centres, radii


def epochs_of(
    times: FloatArray,
    beacon_ids: Sequence[str],
    ranges: FloatArray,
    anchors: Mapping[str, Anchor],
    motion: MotionBound,
    window: float,
    at: FloatArray,
    scale: tuple[float, float] | None = None,
) -> list[Epoch]:
    """The epoch at each time of ``at``: the ranges within ``window`` s, to known anchors.

    ``scale``: the interval of the unknown range scale (None: ``s = 1``).

    Ranges to a beacon without an anchor are left out (the caller reports
    them); a range whose slack is infinite (outside the motion bound's span)
    is left out too, since it constrains nothing.
    """
    t, ids, r, centres, radii = anchored_ranges(times, beacon_ids, ranges, anchors, scale)
    out = []
    for t0 in np.asarray(at, dtype=np.float64):
        lo = int(np.searchsorted(t, t0 - window, side="left"))
        hi = int(np.searchsorted(t, t0 + window, side="right"))
        span = slice(lo, hi)
        slack = motion.radius(float(t0), t[span]) + radii[span]
        keep = np.isfinite(slack)
        out.append(
            Epoch(
                float(t0),
                tuple(i for i, k in zip(ids[span], keep, strict=True) if k),
                centres[span][keep],
                r[span][keep],
                slack[keep],
                t[span][keep],
            )
        )
    return out
