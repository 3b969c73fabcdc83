"""Sanity of units: ranges, positions and band that cannot be in the same unit.

Three facts hold for ranges ``r`` read with a scale ``s`` in ``[s_min,
s_max]`` within a band ``E`` of the true distances, whatever the unit:

* **ranges vary no faster than the robot moves**: ``|s r_i - s r_j| <= |p_i -
  p_j| + 2 E`` (triangle inequality), so the spread of a beacon's ranges (5th
  to 95th percentile, outliers aside) is at most ``(D + 2 E) / s_min``, ``D``
  the extent (bounding-box diagonal) of its robot positions;
* **a beacon reached from every position is near them**: the robot positions
  lie within ``s_max r_max + E`` of the beacon, so ``D <= 2 (s_max r_max + E)``;
* **ranges are not far larger than the scene**: with an initial box, every
  consistent range is at most the largest distance from a robot position to the
  box (plus ``E``) over ``s_min``; without one, a median range more than
  ``FAR`` times the trajectory's extent leaves the beacon poorly determined at
  best (ranges of 337 on a 2.1 m trajectory: centimetres read as metres?).

A violation by a factor :data:`SLACK` or more gives a warning naming the
units the factor suggests; a band wider than a quarter of the scene (``E >
max(D, median r) / 4``) gives one too (the search would keep most of the box).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox_range.io.measurements import BeaconData

__all__ = ["FAR", "SLACK", "UnitsCheck", "check_units"]

FloatArray = NDArray[np.float64]

#: A rule broken by this factor (or more) warns.
SLACK = 3.0
#: Without a box: a median range over ``FAR`` times the trajectory's extent warns.
FAR = 20.0
_UNITS = {1: "", 10: "decimetres", 100: "centimetres", 1000: "millimetres"}


@dataclass(frozen=True)
class UnitsCheck:
    """The warnings (empty: the units look consistent) and the figures they come from.

    ``extent`` is the trajectory's extent (bounding-box diagonal of every robot
    position), ``median_range`` the median of every range.
    """

    warnings: tuple[str, ...]
    extent: float
    median_range: float


def _extent(points: FloatArray) -> float:
    return float(np.linalg.norm(np.max(points, axis=0) - np.min(points, axis=0)))


def _factor(ratio: float, larger: str, smaller: str) -> str:
    """``: are the ranges in centimetres and the positions in metres?`` for a ratio near 100."""
    k = round(math.log10(ratio)) if ratio > 0 else 0
    power = 10**k
    if power in _UNITS and k >= 1 and abs(math.log10(ratio) - k) < 0.5:
        return (
            f": are the {larger} in {_UNITS[power]} and the {smaller} in metres? "
            f"(if so, divide the {larger} by {power})"
        )
    return f": are the {larger} and the {smaller} in the same unit?"


def check_units(
    beacons: Sequence[BeaconData],
    error_bound: float | None = None,
    box: tuple[Sequence[float], Sequence[float]] | None = None,
    scale_interval: tuple[float, float] = (0.8, 1.2),
) -> UnitsCheck:
    """Warnings when the ranges, the robot positions and the band disagree in units.

    ``error_bound`` None (not chosen yet) counts as 0 in the rules and skips the
    band check; ``box`` is the initial position box when the user gave one.
    """
    s_min, s_max = (float(v) for v in scale_interval)
    e = float(error_bound or 0.0)
    points = np.concatenate([b.positions for b in beacons])
    ranges = np.concatenate([b.ranges for b in beacons])
    extent, r_med = _extent(points), float(np.median(ranges))
    warnings: list[str] = []
    band = "" if error_bound is None else f"E = {e:g} and "
    for b in beacons:
        spread = float(np.subtract(*np.percentile(b.ranges, [95, 5])))
        d = _extent(b.positions)
        allowed = (d + 2 * e) / s_min
        if spread > SLACK * allowed and spread > 0:
            # The ratio only bounds the unit factor from below: no unit is named from it.
            warnings.append(
                f"beacon {b.id}: its ranges vary by {spread:.3g} while the robot moves "
                f"within {d:.3g} (at most {allowed:.3g} with {band}s >= {s_min:g}): are the "
                "ranges and the positions in the same unit?"
            )
        reach = 2 * (s_max * float(np.max(b.ranges)) + e)
        if d > SLACK * reach:
            warnings.append(
                f"beacon {b.id}: the robot positions span {d:.3g} but no range exceeds "
                f"{float(np.max(b.ranges)):.3g} (a beacon reached from all of them is within "
                f"{reach / 2:.3g} of each)" + _factor(d / reach, "positions", "ranges")
            )
    if box is not None:
        corners = np.array(np.meshgrid(*zip(*box, strict=True), indexing="ij")).reshape(
            points.shape[1], -1
        )
        far = float(np.max(np.linalg.norm(points[:, :, None] - corners[None, :, :], axis=1)))
        most = (far + e) / s_min
        if r_med > SLACK * most:
            warnings.append(
                f"the median range {r_med:.3g} exceeds {most:.3g}, the farthest any point of the "
                f"box is from the trajectory" + _factor(r_med / most, "ranges", "positions")
            )
    elif extent > 0 and r_med > FAR * extent:
        warnings.append(
            f"the median range {r_med:.3g} is {r_med / extent:.0f} times the trajectory's extent "
            f"{extent:.3g}" + _factor(r_med / extent, "ranges", "positions")
        )
    scene = max(extent, r_med)
    if error_bound is not None and e > scene / 4:
        warnings.append(
            f"the band E = {e:g} is wider than a quarter of the scene ({scene:.3g}: the "
            "trajectory's extent or the median range): are E and the ranges in the same unit? "
            "The search would keep most of the box."
        )
    return UnitsCheck(tuple(warnings), extent, r_med)
