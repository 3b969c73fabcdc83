"""``sosbox.core.recentre`` does what the range mapping's own re-centring does.

The range families' parameters are ``(p_1, ..., p_n, r[, e, r_lo])``: the robot
position moves with the axes, the range terms do not.
"""

from __future__ import annotations

import numpy as np
import pytest
import synthetic

import sosbox
from sosbox.plugin_api import exact_origin, recentre, shift_outward
from sosbox_range import BeaconData, MapOptions, map_beacon, mapping
from sosbox_range.families import build_family, family_name, family_parameters

OFFSETS = {"utm": (5.0e5 + 0.37, 4.6e6 - 0.81), "ecef": (-3.7e6 + 0.21, 6.0e6 + 0.93)}


def axes(dim: int, n_params: int) -> tuple[int | None, ...]:
    return (*range(dim), *(None,) * (n_params - dim))


Corners = tuple[tuple[float, ...], tuple[float, ...]]


def far_beacon(offset: tuple[float, float]) -> tuple[BeaconData, np.ndarray, Corners]:
    o = np.asarray(offset)
    pos = synthetic.lawnmower(40) + o
    truth = np.array([3.31, -2.47]) + o
    box = (tuple(o - 20.0), tuple(o + 20.0))
    return BeaconData("far", pos, synthetic.ranges(pos, truth)), truth, box


@pytest.mark.parametrize("name", sorted(OFFSETS))
@pytest.mark.parametrize("error_bound", [0.0, 0.5])
def test_same_origin_and_local_box_as_the_range_mapping(name: str, error_bound: float) -> None:
    old_origin = getattr(mapping, "local_origin", None)
    old_shift = getattr(mapping, "_shift_outward", None)
    if old_origin is None or old_shift is None:
        pytest.skip("the range mapping re-centres with sosbox.core.recentre itself")
    beacon, _, (lo, hi) = far_beacon(OFFSETS[name])
    lo_, hi_ = np.asarray(lo), np.asarray(hi)
    theta = family_parameters(beacon.positions, beacon.ranges, error_bound)
    origin = exact_origin(theta, axes(2, theta.shape[1]), lo_, hi_)
    want = old_origin(beacon.positions, lo_, hi_)
    assert np.any(origin) and np.array_equal(origin, want)
    local = recentre(theta, axes(2, theta.shape[1]), lo_, hi_)
    old_lo, old_hi = old_shift(lo_, hi_, want)
    assert np.array_equal(local.lo, old_lo) and np.array_equal(local.hi, old_hi)
    moved = family_parameters(beacon.positions - want, beacon.ranges, error_bound)
    assert np.array_equal(local.parameters, moved)


@pytest.mark.parametrize("name", sorted(OFFSETS))
def test_a_search_through_recentre_gives_the_mapped_box(name: str) -> None:
    beacon, truth, (lo, hi) = far_beacon(OFFSETS[name])
    mapped = map_beacon(beacon, MapOptions.create(box=(lo, hi)), truth=truth)
    theta = family_parameters(beacon.positions, beacon.ranges, 0.0)
    local = recentre(theta, axes(2, theta.shape[1]), lo, hi)
    assert local.moved
    result = sosbox.search(
        build_family(family_name(2, 0.0)), local.parameters, (local.lo, local.hi)
    )
    result = result.translated(local.origin)
    assert result.best is not None and mapped.box is not None
    assert (result.best.lo, result.best.hi) == mapped.box
    assert result.best.box.contains(truth)
    back_lo, back_hi = shift_outward(local.lo, local.hi, local.origin)
    assert np.all(back_lo <= lo) and np.all(back_hi >= hi)
