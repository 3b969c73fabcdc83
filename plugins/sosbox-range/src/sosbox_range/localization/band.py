"""``sosbox locate --error-bound auto``: the band from the residuals along a first path.

The band of ``sosbox map`` comes from residuals at the beacon's own fit;
here the unknown is the path, so a first, cheaper run gives one: every
:data:`SUBSAMPLE`-th epoch is located with a provisional band ``E0`` (a
fraction :data:`PROVISIONAL` of the median range: wide, so that the budgets
stay small), and ``E = 2 sigma + |centre|`` of the residuals ``c r - |x(t) -
p|`` of the ranges taken at those epochs' times, at their estimates (the
clipped spread and centre of :func:`~sosbox_range.mapping.band.robust_spread`,
as ``sosbox map`` chooses its band), rounded up to 3 digits.  The first
path's own error is in those residuals, so the band errs wide.  The
guarantee of the final run is conditional on the chosen band, as in
``sosbox map``; the JSON's ``settings.chosen.error_bound`` says how it was
made.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError
from sosbox_range.localization.epochs import Anchor, anchored_ranges, epoch_times
from sosbox_range.localization.motion import MotionBound
from sosbox_range.mapping.band import robust_spread
from sosbox_range.mapping.choices import DIGITS, rounded_to_digits
from sosbox_range.models.range_models import BoundedError

__all__ = ["PROVISIONAL", "ROUNDS", "SUBSAMPLE", "ChosenBand", "choose_band"]

FloatArray = NDArray[np.float64]

#: Every this many epochs are located in the first run.
SUBSAMPLE = 10
#: The provisional band, as a fraction of the median range.
PROVISIONAL = 0.05
#: First runs at most: each with the band of the last, until it changes by under 10 %.
ROUNDS = 3


@dataclass(frozen=True)
class ChosenBand:
    """The band ``value`` and the figures it came from."""

    value: float
    sigma: float
    centre: float
    n_residuals: int
    provisional: float
    how: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "value": self.value,
            "sigma": self.sigma,
            "centre": self.centre,
            "n_residuals": self.n_residuals,
            "provisional": self.provisional,
            "how": self.how,
        }


def choose_band(
    times: FloatArray,
    beacon_ids: Sequence[str],
    ranges: FloatArray,
    anchors: Mapping[str, Anchor],
    motion: MotionBound,
    options: Any,
) -> ChosenBand:
    """The band for a run of ``options`` (a ``LocateOptions``)."""
    from sosbox_range.localization.locate import locate

    t, _, r, centres, _ = anchored_ranges(times, beacon_ids, ranges, anchors, options.scale)
    e0 = rounded_to_digits(PROVISIONAL * float(np.median(r)), up=True)
    if not e0 > 0:
        raise DataError("--error-bound auto: the ranges have a median of 0")
    every = epoch_times(t, None)[::SUBSAMPLE]  # at range times, whatever --every
    band = e0
    for _ in range(ROUNDS):
        centre, sigma, n = _residual_spread(
            t,
            r,
            centres,
            locate(
                times,
                beacon_ids,
                ranges,
                anchors,
                motion,
                replace(options, model=BoundedError(band), at=every),
            ),
        )
        value = rounded_to_digits(2 * sigma + abs(centre), up=True)
        if not value > 0:
            raise DataError("--error-bound auto: the residuals have no spread (exact ranges?)")
        settled = abs(value - band) <= 0.1 * band
        band = value
        if settled:
            break
    how = (
        f"E = 2 sigma + |centre| = {band:g} (rounded up to {DIGITS} digits), sigma = {sigma:.3g}, "
        f"centre = {centre:.2g} of {n} residuals c r - |x(t) - p| at a first run's "
        f"estimates (every {SUBSAMPLE}th epoch, from the band {e0:g}, {ROUNDS} rounds at most)"
    )
    return ChosenBand(band, sigma, centre, n, e0, how)


def _residual_spread(
    t: FloatArray, r: FloatArray, centres: FloatArray, first: Any
) -> tuple[float, float, int]:
    """``(centre, sigma, n)`` of the residuals of the ranges taken at the located epochs' times."""
    fitted = [(e.t, e.estimate) for e in first.epochs if e.estimate is not None]
    if len(fitted) < 2:
        raise DataError("--error-bound auto: the first run located fewer than 2 epochs")
    ft = np.array([f[0] for f in fitted])
    fx = np.array([f[1] for f in fitted], dtype=np.float64)
    at = np.searchsorted(ft, t).clip(0, ft.size - 1)
    inside = ft[at] == t  # ranges taken at a located epoch's time: no interpolation error
    residuals = r[inside] - np.linalg.norm(fx[at[inside]] - centres[inside], axis=1)
    centre, sigma = robust_spread(residuals)
    return centre, sigma, int(residuals.size)
