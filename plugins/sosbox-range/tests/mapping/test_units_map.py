"""``sosbox map`` at any unit: data at unit 2^k maps as at unit 1, bit for bit, times 2^k.

Coordinates, ranges, the error bound and the box scale by ``2^k`` (exact in
floating point), areas and volumes by ``2^(k dim)``; the scale ``s`` and every
count are unit-free.  The search works on box-normalised coordinates, so the
paving must not move by a single bit, from 2^-200 (ranges of 1e-60 m) to
2^280 (1e85 m, where every certificate used to be rejected).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import synthetic

from sosbox_range import BeaconData, MapOptions, map_beacons
from sosbox_range.io.measurements import Measurements
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.models.range_models import BoundedError, ScaledRange

BEACON = {2: np.array([3.1, -2.3]), 3: np.array([3.1, -2.3, 1.1])}


def _data(dim: int, exponent: int, scale: float) -> Measurements:
    s = 2.0**exponent
    robots = synthetic.circle(24, dim=dim)
    ranges = synthetic.ranges(robots, BEACON[dim]) * scale
    ranges[3] = 20.0  # one gross outlier
    return Measurements("units", dim, (BeaconData("A", robots * s, ranges * s),))


def _mapped(dim: int, exponent: int, model: str) -> BeaconResult:
    s = 2.0**exponent
    e = 0.05 * s
    chosen = BoundedError(e) if model == "range" else ScaledRange(e)
    options = MapOptions.create(
        model=chosen, min_size=(1e-3 if dim == 2 else 1e-2) * s**dim, outlier_fraction=0.1
    )
    result = map_beacons(_data(dim, exponent, 0.97 if model == "scale" else 1.0), options)
    (beacon,) = result.beacons
    assert isinstance(beacon, BeaconResult)
    return beacon


def _in_unit_one(beacon: BeaconResult, exponent: int) -> dict[str, Any]:
    """What must not depend on the unit: corners divided by 2^k, counts, kinds and s."""
    s, dim = 2.0**exponent, beacon.dim
    assert beacon.box is not None and beacon.search is not None
    leaves_lo, leaves_hi = beacon.search.leaves_lo.copy(), beacon.search.leaves_hi.copy()
    leaves_lo[:, :dim] /= s
    leaves_hi[:, :dim] /= s
    return {
        "box": (np.divide(beacon.box[0], s).tolist(), np.divide(beacon.box[1], s).tolist()),
        "size": beacon.size / s**dim if beacon.size is not None else None,
        "leaves": (leaves_lo.tolist(), leaves_hi.tolist(), beacon.search.leaf_kinds.tolist()),
        "status": beacon.status,
        "stats": beacon.stats,
        "outliers": (beacon.outliers_tolerated, beacon.outliers),
        "unknowns": beacon.unknowns,
        "kinds": beacon.cluster_kinds,
    }


@pytest.mark.parametrize(
    ("dim", "model", "exponent"),
    [
        (2, "range", -200),
        (2, "range", 280),
        (2, "scale", -200),
        (2, "scale", 280),
        (3, "range", -100),
        (3, "range", 280),
    ],
)
def test_a_beacon_maps_alike_at_every_unit(dim: int, model: str, exponent: int) -> None:
    one = _in_unit_one(_mapped(dim, 0, model), 0)
    assert one["status"] == "ok"
    assert _in_unit_one(_mapped(dim, exponent, model), exponent) == one
