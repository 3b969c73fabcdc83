"""The band of ``sosbox calibrate --error-bound auto``, chosen from the surveyed beacons.

The rule is :func:`~sosbox_range.mapping.band.band_from_surveyed`'s: at each
surveyed position ``x``, ``s`` is fitted per beacon (robustly, within the
searched scale interval) and the residuals ``s r - |x - p|`` of all the chosen
beacons are pooled; ``E = 2 sigma_hat + |centre|`` of them (the clipped
spread and centre of :func:`~sosbox_range.mapping.band.robust_spread`),
floored at the ranges' resolution, then rounded up to 3 significant digits
as ``sosbox map`` rounds its chosen band.

**Chosen before the consensus, from every chosen beacon.**  A surveyed
beacon contradicting the others cannot narrow the band:

* a beacon read with another scale gets its own fitted ``s``, so its
  residuals are as small as a good beacon's;
* gross outliers and a survey error larger than the noise give residuals far
  from the centre, which the clipped spread leaves out (they fall outside
  ``2.5 sigma``); what remains of them can only widen the band.

A wider band widens every certified interval but keeps it sound; a narrower
one would risk pruning the true scale.  So the band is chosen once, from all
the chosen beacons, and the consensus then runs on intervals certified with
it.  The guarantee is conditional on the chosen band: ranges off by more
than ``E`` are outliers the budgets must tolerate.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from sosbox_range.mapping.band import Band, band_from_surveyed
from sosbox_range.mapping.choices import DIGITS, rounded_to_digits

if TYPE_CHECKING:
    from sosbox_range.io.measurements import Measurements

__all__ = ["ChosenBand", "choose_band"]


@dataclass(frozen=True)
class ChosenBand:
    """The band ``E`` used and the estimate it came from.

    Attributes
    ----------
    value
        ``E`` as used: ``band.error_bound`` rounded up to :data:`DIGITS` digits.
    band
        The surveyed beacons' band (:class:`~sosbox_range.mapping.band.Band`).
    how
        One sentence with the figures, for the table and the file.
    """

    value: float
    band: Band
    how: str

    def to_dict(self) -> dict[str, Any]:
        """The ``settings.chosen.error_bound`` record of the calibration file."""
        return {**self.band.to_dict(), "value": self.value, "how": self.how}


def choose_band(
    measurements: Measurements,
    surveyed: Mapping[str, Sequence[float]],
    beacons: Sequence[str],
    scale_interval: tuple[float, float],
) -> ChosenBand:
    """The band of the beacons ``beacons`` (surveyed, with ranges) searched in ``scale_interval``.

    ``E = max(2 sigma_hat + |centre|, floor)`` of the pooled residuals ``s_b r
    - |x_b - p|`` (``s_b`` each beacon's robust fit), rounded up to
    :data:`DIGITS` significant digits; deterministic.
    """
    band = band_from_surveyed(
        [measurements.beacon(b) for b in beacons],
        {b: surveyed[b] for b in beacons},
        scale_interval,
    )
    e = max(rounded_to_digits(band.error_bound, up=True), band.error_bound)
    how = f"{band.how}; E = {e:g} as used (rounded up to {DIGITS} digits)"
    return ChosenBand(e, band, how)
