"""Certifying the range scale from beacons whose positions are surveyed.

With the beacon position ``x`` known, each range ``r`` measured from the robot
position ``p`` constrains only the scale ``s`` of the ranges::

    |s r - d| <= e,   d = |x - p|

The distance ``d`` is irrational, so it enters as a bracket ``d_lo <= d <=
d_hi`` of doubles (computed exactly, with rationals) and the band as two
constraints linear in ``s``, polynomial in the parameters ``(r, e, d_lo,
d_hi)``::

    upper:  s r + e - d_lo >= 0     (s r + e >= d >= d_lo)
    lower:  d_hi + e - s r >= 0     (d_hi >= d >= s r - e)

Both hold at the true ``s`` for every geometry (no squaring, so no condition
``s r >= e`` as in the scaled mapping model).  A 1-D sosbox search over
``[lo, hi]`` per beacon keeps every ``s`` violating at most the tolerated
outliers; the beacon's certified interval is the hull of its surviving
leaves.  The calibration is the intersection over the beacons that agree:
the largest set whose intervals share a point
(:mod:`~sosbox_range.mapping.calibration_consensus`; ``consensus=False``:
every beacon, any contradiction an error).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from fractions import Fraction
from functools import cache
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import ConfigError, DataError, positive
from sosbox_range.mapping.calibration_band import ChosenBand, choose_band
from sosbox_range.mapping.calibration_consensus import (
    Dropped,
    auto_budget,
    consensus,
    fewest_violated,
)
from sosbox_range.mapping.calibration_file import (
    FORMAT,
    FORMAT_VERSION,
    READ_VERSIONS,
    load_calibration,
)
from sosbox_range.models.range_models import ScaledRange

if TYPE_CHECKING:
    from sosbox.plugin_api import ConstraintFamily, FamilyTemplate, SearchResult, Settings
    from sosbox_range.io.measurements import Measurements

__all__ = [
    "FAMILY",
    "FORMAT",
    "FORMAT_VERSION",
    "READ_VERSIONS",
    "BeaconScale",
    "Calibration",
    "calibrate",
    "calibrate_beacon",
    "distance_bracket",
    "load_calibration",
]

FloatArray = NDArray[np.float64]

#: ``K`` of ``--outliers auto`` for calibrate (the position is known: a small margin).
AUTO_K = 1.0
#: ``error_bound=AUTO``: the band chosen from the surveyed beacons (:func:`choose_band`).
AUTO: Literal["auto"] = "auto"
FAMILY = "range-calibration"
DEFAULT_RESOLUTION = 1e-4


#: The Gram coefficient tables of the 1-D family ``(s; r, e, d_lo, d_hi)``, ``Q = (s, 1)``:
#: ``s r + e - d_lo >= 0`` and ``d_hi + e - s r >= 0`` (upper triangles, row by row;
#: the sympy declaration :func:`declare` gives the same, checked by the tests).
_Entry = tuple[tuple[str | int, tuple[int, ...]], ...]
_TABLES: tuple[tuple[Literal["ge"], tuple[_Entry, ...]], ...] = (
    ("ge", ((), (("1/2", (1, 0, 0, 0)),), ((1, (0, 1, 0, 0)), (-1, (0, 0, 1, 0))))),
    ("ge", ((), (("-1/2", (1, 0, 0, 0)),), ((1, (0, 0, 0, 1)), (1, (0, 1, 0, 0))))),
)
_DESCRIPTION = "range scale, beacon known: d_lo - e <= s r <= d_hi + e"


def declare() -> ConstraintFamily:
    """The sympy declaration of the calibration family (what :data:`_TABLES` hold)."""
    import sympy

    from sosbox.plugin_api import ConstraintFamily

    s, r, e, d_lo, d_hi = sympy.symbols("s r e d_lo d_hi")
    return ConstraintFamily(
        FAMILY,
        (s,),
        (r, e, d_lo, d_hi),
        [(s * r + e - d_lo, "ge"), (d_hi + e - s * r, "ge")],
        description=_DESCRIPTION,
    )


@cache
def _template() -> FamilyTemplate:
    """The 1-D family's template, from :data:`_TABLES` (no sympy; built once per process)."""
    from sosbox import polynomial_family

    return polynomial_family(FAMILY, ("s",), ("r", "e", "d_lo", "d_hi"), _TABLES, _DESCRIPTION)


def _sqrt_bracket(d2: Fraction) -> tuple[float, float]:
    """Doubles ``lo <= sqrt(d2) <= hi``, adjacent or equal (checked exactly)."""
    d = math.sqrt(float(d2))
    lo = hi = d
    while lo > 0 and Fraction(lo) ** 2 > d2:
        lo = math.nextafter(lo, -math.inf)
    while Fraction(hi) ** 2 < d2:
        hi = math.nextafter(hi, math.inf)
    return lo, hi


def distance_bracket(
    positions: FloatArray, beacon: Sequence[float]
) -> tuple[FloatArray, FloatArray]:
    """``d_lo <= |x - p_k| <= d_hi`` per robot position ``p_k``, ``x = beacon``.

    ``|x - p|^2`` is computed exactly in rationals, its root bracketed by
    doubles at most one ulp apart.
    """
    x = [Fraction(float(v)) for v in beacon]
    lo, hi = [], []
    for row in np.asarray(positions, dtype=np.float64):
        d2 = sum(
            ((Fraction(float(p)) - xi) ** 2 for p, xi in zip(row, x, strict=True)), Fraction(0)
        )
        a, b = _sqrt_bracket(d2)
        lo.append(a)
        hi.append(b)
    return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)


def calibration_parameters(
    positions: FloatArray, ranges: FloatArray, beacon: Sequence[float], error_bound: float
) -> FloatArray:
    """The ``(N, 4)`` rows ``(r, e, d_lo, d_hi)`` of the calibration family."""
    d_lo, d_hi = distance_bracket(positions, beacon)
    r = np.asarray(ranges, dtype=np.float64)
    return np.column_stack([r, np.full_like(r, error_bound), d_lo, d_hi])


@dataclass(frozen=True)
class BeaconScale:
    """The scale interval certified by one surveyed beacon.

    ``[lo, hi]`` holds every ``s`` of the scale interval violating at most
    ``outliers_tolerated`` of the beacon's ``n_measurements`` bands;
    ``pieces`` counts the disjoint parts of the surviving leaves (1: an
    interval).  ``lo``/``hi`` are None when no scale survives.
    ``fewest_violated`` (``--outliers auto``) is the exact fewest number of
    bands any ``s`` of the scale interval violates; ``kept`` whether the
    beacon is in the consensus.
    """

    id: str
    lo: float | None
    hi: float | None
    pieces: int
    n_measurements: int
    outliers_tolerated: int
    complete: bool
    elapsed: float
    fewest_violated: int | None = None
    kept: bool = True

    def to_dict(self) -> dict[str, Any]:
        """The entry of ``per_beacon`` in the calibration file."""
        out: dict[str, Any] = {
            "lo": self.lo,
            "hi": self.hi,
            "n_measurements": self.n_measurements,
            "outliers_tolerated": self.outliers_tolerated,
            "pieces": self.pieces,
            "complete": self.complete,
            "elapsed": self.elapsed,
            "kept": self.kept,
        }
        if self.fewest_violated is not None:
            out["fewest_violated"] = self.fewest_violated
        return out


@dataclass(frozen=True)
class Calibration:
    """The certified scale ``[lo, hi]``: the intersection of the kept beacons' intervals.

    ``bounded_by`` names the beacons whose intervals give ``lo`` and ``hi``;
    ``dropped`` the beacons left out (the consensus), each with why;
    ``chosen`` the band chosen from the data (``error_bound="auto"``; None: given).
    """

    lo: float
    hi: float
    dim: int
    per_beacon: tuple[BeaconScale, ...]
    bounded_by: tuple[str, str]
    settings: dict[str, Any]
    dropped: tuple[Dropped, ...] = ()
    chosen: ChosenBand | None = None

    @property
    def width(self) -> float:
        """``hi - lo``."""
        return self.hi - self.lo

    def to_dict(self, inputs: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The JSON calibration file (``inputs``: e.g. the paths it was made from)."""
        out: dict[str, Any] = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "scale": {"lo": self.lo, "hi": self.hi},
            "dim": self.dim,
            "settings": self.settings,
            "per_beacon": {b.id: b.to_dict() for b in self.per_beacon},
            "bounded_by": {"lo": self.bounded_by[0], "hi": self.bounded_by[1]},
            "kept": [b.id for b in self.per_beacon if b.kept],
            "dropped": {d.id: d.to_dict() for d in self.dropped},
        }
        if inputs is not None:
            out["inputs"] = dict(inputs)
        return out


def _pieces(lo: FloatArray, hi: FloatArray) -> int:
    """The number of connected parts of the union of intervals ``[lo_k, hi_k]``."""
    order = np.argsort(lo)
    count, reach = 0, -math.inf
    for k in order:
        if lo[k] > reach:
            count += 1
        reach = max(reach, float(hi[k]))
    return count


def _beacon_scale(beacon_id: str, result: SearchResult) -> BeaconScale:
    from sosbox.plugin_api import LeafKind

    alive = result.leaf_kinds != LeafKind.DEAD_END
    hull = result.surviving_interval(0)
    lo, hi = (None, None) if hull is None else hull
    return BeaconScale(
        beacon_id,
        lo,
        hi,
        _pieces(result.leaves_lo[alive, 0], result.leaves_hi[alive, 0]),
        result.n_measurements,
        result.outliers_tolerated,
        result.complete,
        result.elapsed,
    )


def _search_settings(
    settings: Settings | None, outlier_fraction: float, resolution: float
) -> Settings:
    from sosbox.plugin_api import Settings, apply_overrides

    wanted = "a finite number > 0"
    positive(resolution, "resolution", wanted=wanted, bound=wanted, is_normal=True)
    base = settings or Settings()
    base = apply_overrides(base, {"min_size": float(resolution)})
    return apply_overrides(base, {"outlier_fraction": outlier_fraction})


def calibrate_beacon(
    beacon_id: str,
    positions: FloatArray,
    ranges: FloatArray,
    position: Sequence[float],
    model: ScaledRange,
    settings: Settings,
) -> BeaconScale:
    """The scale interval certified by one beacon at the surveyed ``position``.

    ``model`` gives the error bound and the searched interval; ``settings``
    the search (``min_size``: the resolution on ``s``).
    """
    params = calibration_parameters(positions, ranges, position, model.error_bound)
    return _search_beacon(beacon_id, params, model, settings)


def _search_beacon(
    beacon_id: str, params: FloatArray, model: ScaledRange, settings: Settings
) -> BeaconScale:
    from sosbox.plugin_api import search

    lo, hi = model.scale_interval
    result = search(_template(), params, ([lo], [hi]), settings=settings)
    return _beacon_scale(beacon_id, result)


def _auto_beacon(
    beacon_id: str, params: FloatArray, model: ScaledRange, settings: Settings, k: float
) -> BeaconScale:
    """:func:`calibrate_beacon` tolerating ``c + ceil(K sqrt(c + 1))``, ``c`` the exact fewest."""
    from sosbox_range.mapping.budget import fraction_for

    n = params.shape[0]
    fewest, _ = fewest_violated(params, model.scale_interval)
    fraction = fraction_for(auto_budget(fewest, k, n), n)
    found = _search_beacon(beacon_id, params, model, replace(settings, outlier_fraction=fraction))
    return replace(found, fewest_violated=fewest)


def _chosen(
    measurements: Measurements,
    surveyed: Mapping[str, Sequence[float]],
    beacons: Sequence[str] | None,
) -> list[str]:
    """The surveyed beacons to calibrate on (all surveyed ones by default), checked."""
    ids = list(surveyed) if beacons is None else [str(b) for b in beacons]
    if not ids:
        raise DataError("no surveyed beacons to calibrate on")
    for b in ids:
        if b not in surveyed:
            raise DataError(
                f"beacon {b!r} is not surveyed (surveyed beacons: {', '.join(surveyed)})"
            )
        if b not in measurements.ids:
            raise DataError(
                f"surveyed beacon {b!r} has no ranges in {measurements.source} "
                f"(beacons with ranges: {', '.join(measurements.ids)}); choose with --beacon"
            )
        if len(surveyed[b]) != measurements.dim:
            raise DataError(
                f"beacon {b!r}: the survey has {len(surveyed[b])} coordinates but "
                f"the measurements are {measurements.dim}D"
            )
    if len(set(ids)) != len(ids):
        raise DataError(f"a beacon is chosen twice: {', '.join(ids)}")
    return ids


def _intersect(scales: Sequence[BeaconScale], model: ScaledRange) -> tuple[float, float, str, str]:
    """``[max lo, min hi]`` over the beacons and the beacons giving them; DataError if empty."""
    e, (s_lo, s_hi) = model.error_bound, model.scale_interval
    for b in scales:
        if b.lo is None or b.hi is None:
            raise DataError(
                f"inconsistent calibration: no scale in [{s_lo:g}, {s_hi:g}] fits beacon {b.id!r} "
                f"(error bound {e:g}, at most {b.outliers_tolerated} of {b.n_measurements} "
                "outliers): raise the error bound or the outlier fraction"
            )
    low = max(scales, key=lambda b: b.lo or 0.0)
    high = min(scales, key=lambda b: b.hi or 0.0)
    assert low.lo is not None and high.hi is not None
    if low.lo > high.hi:
        raise DataError(
            f"inconsistent calibration: beacon {low.id!r} needs s >= {low.lo:.6g} but beacon "
            f"{high.id!r} needs s <= {high.hi:.6g} (error bound {e:g}): the error bound is too "
            "small or too few outliers are tolerated"
        )
    return low.lo, high.hi, low.id, high.id


def calibrate(
    measurements: Measurements,
    surveyed: Mapping[str, Sequence[float]],
    error_bound: float | Literal["auto"],
    outlier_fraction: float = 0.0,
    scale_interval: tuple[float, float] = (0.8, 1.2),
    beacons: Sequence[str] | None = None,
    *,
    resolution: float = DEFAULT_RESOLUTION,
    settings: Settings | None = None,
    auto_outliers: float | None = None,
    robust: bool = True,
    min_beacons: int | None = None,
) -> Calibration:
    """Certify the range scale ``s`` from the ranges to surveyed beacons.

    Every ``s`` in ``scale_interval`` for which each kept beacon has at most
    its tolerated number of its ``N`` ranges outside ``|s r - |x - p|| <=
    error_bound`` lies in the returned ``[lo, hi]``.

    Parameters
    ----------
    measurements
        The ranges (:func:`~sosbox_range.io.measurements.load_measurements`).
    surveyed
        Beacon id -> surveyed position (:func:`~sosbox_range.io.measurements.load_truth`).
    error_bound
        The band ``E``, or ``"auto"``: chosen from the chosen beacons' residuals
        (:func:`~sosbox_range.mapping.calibration_band.choose_band`), before the
        consensus; the result is then guaranteed conditionally on that band
        (``Calibration.chosen``, ``settings.chosen`` in the file).  The budget
        stays as given (``sosbox calibrate`` defaults it to auto then).
    beacons
        The surveyed beacons to use (default: all of ``surveyed``).
    resolution
        The search splits ``s`` down to intervals of this width.
    settings
        Base search settings (backend, verify, guards); ``min_size`` and
        ``outlier_fraction`` are set from ``resolution`` and ``outlier_fraction``.
    auto_outliers
        ``K``: tolerate ``c + ceil(K sqrt(c + 1))`` per beacon, ``c`` the exact
        fewest bands any ``s`` violates (:func:`fewest_violated`), instead of
        ``floor(outlier_fraction * N)``.
    robust
        Keep the largest set of beacons whose intervals share a point and drop
        the others (:func:`~sosbox_range.mapping.calibration_consensus.consensus`);
        False: every beacon must agree.
    min_beacons
        The fewest beacons the consensus must keep (default ``min(2, chosen)``).

    Raises
    ------
    DataError
        A chosen beacon not surveyed or without ranges, or no common scale
        (no beacon fits, a tie, fewer than ``min_beacons`` agree).
    """
    ids = _chosen(measurements, surveyed, beacons)
    chosen = None
    if isinstance(error_bound, str):
        if error_bound != AUTO:
            raise ConfigError(f"error_bound must be a number or {AUTO!r}, got {error_bound!r}")
        searched = ScaledRange(0.0, scale_interval).scale_interval  # checked first
        chosen = choose_band(measurements, surveyed, ids, searched)
        error_bound = chosen.value
    model = ScaledRange(error_bound, scale_interval)
    search_settings = _search_settings(settings, outlier_fraction, resolution)
    need = min(2, len(ids)) if min_beacons is None else _min_beacons(min_beacons)
    scales = []
    for b in ids:
        data = measurements.beacon(b)
        params = calibration_parameters(data.positions, data.ranges, surveyed[b], model.error_bound)
        if auto_outliers is None:
            scales.append(_search_beacon(b, params, model, search_settings))
        else:
            scales.append(_auto_beacon(b, params, model, search_settings, auto_outliers))
    dropped: tuple[Dropped, ...] = ()
    if robust:
        agreed = consensus(scales, need, model.scale_interval)
        lo, hi, (by_lo, by_hi), dropped = agreed.lo, agreed.hi, agreed.bounded_by, agreed.dropped
        out = {d.id for d in dropped}
        scales = [replace(b, kept=b.id not in out) for b in scales]
    else:
        lo, hi, by_lo, by_hi = _intersect(scales, model)
    recorded: dict[str, Any] = {
        "error_bound": model.error_bound,
        "outlier_fraction": None if auto_outliers is not None else search_settings.outlier_fraction,
        "outliers": {"mode": "auto", "K": auto_outliers} if auto_outliers is not None else None,
        "scale_interval": list(model.scale_interval),
        "resolution": search_settings.min_size,
        "beacons": ids,
        "robust": robust,
        "min_beacons": need,
        "backend": search_settings.backend,
        "verify": search_settings.verify,
    }
    if chosen is not None:
        recorded["chosen"] = {"error_bound": chosen.to_dict()}
    return Calibration(
        lo, hi, measurements.dim, tuple(scales), (by_lo, by_hi), recorded, dropped, chosen
    )


def _min_beacons(value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"min_beacons must be an integer >= 1, got {value!r}")
    return value
