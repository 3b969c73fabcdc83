"""The settings a beacon's own data choose: its band and its resolution.

``--error-bound auto`` sets the band ``E`` of the model from the beacon's own
robust fit (:func:`~sosbox_range.mapping.band.band_from_fit`); ``--min-size
auto`` and ``--scale-resolution auto`` set the leaf size and the scale
resolution from ``E`` and the scene
(:func:`~sosbox_range.mapping.leaf_resolution.choose_resolution`).  A search
with chosen settings is guaranteed *conditionally on them*: every point
consistent with all but the tolerated ranges within the chosen band is kept.
The choices and how they were made are returned for the output.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

from sosbox.plugin_api import ConfigError, Settings
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.band import band_from_fit
from sosbox_range.mapping.leaf_resolution import choose_resolution
from sosbox_range.models.range_models import RangeModel, ScaledRange

__all__ = [
    "CHOOSABLE",
    "DIGITS",
    "BeaconChoice",
    "check_choosable",
    "choose_for_beacon",
    "rounded_to_digits",
]

#: The settings the data can choose, in the order they are chosen.
CHOOSABLE = ("error_bound", "min_size", "scale_resolution")


@dataclass(frozen=True)
class BeaconChoice:
    """A beacon's model and settings with the chosen values in, and what was chosen.

    ``chosen`` maps each chosen setting to its JSON record (value and ``how``).
    """

    model: RangeModel
    settings: Settings
    chosen: dict[str, dict[str, Any]]


def check_choosable(model: RangeModel, choose: Iterable[str]) -> frozenset[str]:
    """``choose`` as a set, refused when a name is unknown or the model has no band."""
    names = frozenset(choose)
    unknown = sorted(names - set(CHOOSABLE))
    if unknown:
        raise ConfigError(f"cannot choose {unknown[0]!r} from the data; choose from {CHOOSABLE}")
    if "error_bound" in names and not hasattr(model, "bound"):
        raise ConfigError(
            f"the {model.name} model has no error band to choose (--model scale or bounded)"
        )
    return names


#: Chosen values keep this many significant digits, so a user can type them back.
DIGITS = 3


def rounded_to_digits(value: float, up: bool) -> float:
    """``value`` to :data:`DIGITS` significant digits, rounded up (a band) or down (a size)."""
    if value <= 0 or not math.isfinite(value):
        return value
    step = 10.0 ** (math.floor(math.log10(value)) + 1 - DIGITS)
    units = value / step
    rounded = (math.ceil(units) if up else math.floor(units)) * step
    return float(f"{rounded:.{DIGITS}g}")


def _scale_interval(model: RangeModel) -> tuple[float, float] | None:
    return model.scale_interval if isinstance(model, ScaledRange) else None


def choose_for_beacon(
    beacon: BeaconData, model: RangeModel, settings: Settings, choose: frozenset[str]
) -> BeaconChoice:
    """The model and settings of ``beacon`` with the settings in ``choose`` taken from its data.

    ``error_bound``: ``E = 2 sigma + |centre|`` of the residuals ``s r - |x - p|``
    at the beacon's robust fit, floored at the ranges' resolution, rounded up
    to 3 significant digits.
    ``min_size``, ``scale_resolution``: a leaf of width ``E / 10`` (``min_size = (E/10)^dim``, at
    most a million leaves in the initial box) and ``s`` split down to ``E /
    10`` over the largest range.  Deterministic: the same data give the same
    choice.
    """
    chosen: dict[str, dict[str, Any]] = {}
    interval = _scale_interval(model)
    if "error_bound" in choose:
        band = band_from_fit(beacon, interval)
        e = max(rounded_to_digits(band.error_bound, up=True), band.error_bound)
        model = replace(model, bound=e)  # type: ignore[call-arg]
        how = f"{band.how}; E = {e:g} as used (rounded up to {DIGITS} digits)"
        chosen["error_bound"] = {**band.to_dict(), "value": e, "how": how}
    if choose & {"min_size", "scale_resolution"}:
        if model.error_bound <= 0:
            raise ConfigError(
                f"beacon {beacon.id!r}: the resolution is chosen from the band, "
                "and the band is 0 (give --min-size, or --error-bound > 0 or auto)"
            )
        lo, hi = model.default_box(beacon.positions, beacon.ranges, settings.budget(len(beacon)))
        dim = beacon.dim
        box = (tuple(map(float, lo[:dim])), tuple(map(float, hi[:dim])))
        resolution = choose_resolution(model.error_bound, beacon.ranges, box, interval)
        record: dict[str, Any] = {"how": resolution.how}
        if "min_size" in choose:
            record["min_size"] = rounded_to_digits(resolution.min_size, up=False)
            settings = replace(settings, min_size=record["min_size"])
        step = resolution.scale_resolution
        if "scale_resolution" in choose and isinstance(model, ScaledRange) and step is not None:
            record["scale_resolution"] = rounded_to_digits(step, up=False)
            model = replace(model, scale_resolution=record["scale_resolution"])
        chosen["resolution"] = record
    return BeaconChoice(model, settings, chosen)
