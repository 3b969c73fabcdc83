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
leaves, and the calibration is the intersection over the beacons.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError, positive, real
from sosbox_range.models.range_models import ScaledRange

if TYPE_CHECKING:
    from sosbox.plugin_api import ConstraintFamily, FamilyTemplate, SearchResult, Settings
    from sosbox_range.io.measurements import Measurements

__all__ = [
    "FAMILY",
    "FORMAT",
    "FORMAT_VERSION",
    "BeaconScale",
    "Calibration",
    "calibrate",
    "calibrate_beacon",
    "distance_bracket",
    "load_calibration",
]

FloatArray = NDArray[np.float64]

FORMAT = "sosbox-range-calibration"
FORMAT_VERSION = 1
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
    """

    id: str
    lo: float | None
    hi: float | None
    pieces: int
    n_measurements: int
    outliers_tolerated: int
    complete: bool
    elapsed: float

    def to_dict(self) -> dict[str, Any]:
        """The entry of ``per_beacon`` in the calibration file."""
        return {
            "lo": self.lo,
            "hi": self.hi,
            "n_measurements": self.n_measurements,
            "outliers_tolerated": self.outliers_tolerated,
            "pieces": self.pieces,
            "complete": self.complete,
            "elapsed": self.elapsed,
        }


@dataclass(frozen=True)
class Calibration:
    """The certified scale ``[lo, hi]``: the intersection of the beacons' intervals.

    ``bounded_by`` names the beacons whose intervals give ``lo`` and ``hi``.
    """

    lo: float
    hi: float
    dim: int
    per_beacon: tuple[BeaconScale, ...]
    bounded_by: tuple[str, str]
    settings: dict[str, Any]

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
    from sosbox.plugin_api import search

    params = calibration_parameters(positions, ranges, position, model.error_bound)
    lo, hi = model.scale_interval
    result = search(_template(), params, ([lo], [hi]), settings=settings)
    return _beacon_scale(beacon_id, result)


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
    error_bound: float,
    outlier_fraction: float = 0.0,
    scale_interval: tuple[float, float] = (0.8, 1.2),
    beacons: Sequence[str] | None = None,
    *,
    resolution: float = DEFAULT_RESOLUTION,
    settings: Settings | None = None,
) -> Calibration:
    """Certify the range scale ``s`` from the ranges to surveyed beacons.

    Every ``s`` in ``scale_interval`` for which each chosen beacon has at most
    ``floor(outlier_fraction * N)`` of its ``N`` ranges outside ``|s r - |x -
    p|| <= error_bound`` lies in the returned ``[lo, hi]``.

    Parameters
    ----------
    measurements
        The ranges (:func:`~sosbox_range.io.measurements.load_measurements`).
    surveyed
        Beacon id -> surveyed position (:func:`~sosbox_range.io.measurements.load_truth`).
    beacons
        The surveyed beacons to use (default: all of ``surveyed``).
    resolution
        The search splits ``s`` down to intervals of this width.
    settings
        Base search settings (backend, verify, guards); ``min_size`` and
        ``outlier_fraction`` are set from ``resolution`` and ``outlier_fraction``.

    Raises
    ------
    DataError
        A chosen beacon not surveyed or without ranges, or no common scale.
    """
    model = ScaledRange(error_bound, scale_interval)
    search_settings = _search_settings(settings, outlier_fraction, resolution)
    ids = _chosen(measurements, surveyed, beacons)
    scales = []
    for b in ids:
        data = measurements.beacon(b)
        scales.append(
            calibrate_beacon(b, data.positions, data.ranges, surveyed[b], model, search_settings)
        )
    lo, hi, by_lo, by_hi = _intersect(scales, model)
    recorded = {
        "error_bound": model.error_bound,
        "outlier_fraction": search_settings.outlier_fraction,
        "scale_interval": list(model.scale_interval),
        "resolution": search_settings.min_size,
        "beacons": ids,
        "backend": search_settings.backend,
        "verify": search_settings.verify,
    }
    return Calibration(lo, hi, measurements.dim, tuple(scales), (by_lo, by_hi), recorded)


def _fail(path: Path, why: str) -> DataError:
    return DataError(f"{path}: not a usable range calibration file: {why}")


def _read_json(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else type(exc).__name__
        raise DataError(f"{path}: cannot read the calibration file ({reason})") from None
    try:
        return json.loads(text)
    except (ValueError, RecursionError):
        raise _fail(path, "not JSON") from None


def load_calibration(path: str | Path, dim: int) -> tuple[float, float]:
    """The certified scale ``(lo, hi)`` of a calibration file, for data of ``dim`` dimensions.

    Raises
    ------
    DataError
        (one line) The file is unreadable, not a calibration file, of another
        format version, has no valid ``0 < lo < hi``, or was made from data of
        another dimension.
    """
    p = Path(path)
    doc = _read_json(p)
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise _fail(p, f'"format" is not "{FORMAT}"')
    if doc.get("format_version") != FORMAT_VERSION:
        raise _fail(p, f"format_version {doc.get('format_version')!r} (expected {FORMAT_VERSION})")
    scale = doc.get("scale")
    lo = real(scale.get("lo")) if isinstance(scale, dict) else None
    hi = real(scale.get("hi")) if isinstance(scale, dict) else None
    if lo is None or hi is None:
        raise _fail(p, '"scale" needs finite numbers "lo" and "hi"')
    if not 0 < lo < hi:
        raise _fail(p, f"scale [{lo!r}, {hi!r}] does not satisfy 0 < lo < hi")
    if doc.get("dim") != dim:
        raise DataError(
            f"{p}: the calibration was made from {doc.get('dim')!r}-D data, "
            f"but the measurements are {dim}D"
        )
    return lo, hi
