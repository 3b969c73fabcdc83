"""The range mapping re-centres far-from-origin data with ``sosbox.core.recentre``.

The range families' parameters are ``(p_1, ..., p_n, r[, e, r_lo])``: the robot
position moves with the axes, the range terms do not.
"""

from __future__ import annotations

import numpy as np
import pytest
import synthetic

import sosbox
from sosbox.plugin_api import recentre, shift_outward
from sosbox_range import BeaconData, MapOptions, map_beacon
from sosbox_range.models.families import build_family, family_name, family_parameters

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
