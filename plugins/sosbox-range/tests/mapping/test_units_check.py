"""The units sanity warnings."""

from __future__ import annotations

import band_sets
import numpy as np
import pytest

from sosbox_range.io.measurements import BeaconData, load_measurements, plaza1
from sosbox_range.mapping.band import band_from_fit
from sosbox_range.mapping.units import check_units


def _auto(beacons: tuple[BeaconData, ...]) -> float:
    return max(band_from_fit(b).error_bound for b in beacons)


def test_centimetre_ranges_warn_and_name_the_unit() -> None:
    data = band_sets.centimetres()
    check = check_units(data.beacons)
    assert check.warnings
    named = [w for w in check.warnings if "centimetres" in w]
    assert named and all("divide the ranges by 100" in w for w in named)
    # The spread of the ranges only bounds the factor from below: it names no unit.
    assert all("same unit" in w for w in check.warnings if "vary by" in w)


def test_centimetre_ranges_with_a_box_warn() -> None:
    data = band_sets.centimetres()
    box = ((0.0, 0.0), (2.4, 2.4))
    assert any("box" in w for w in check_units(data.beacons, box=box).warnings)


def test_centimetre_positions_warn() -> None:
    data = band_sets.room()
    beacons = [BeaconData(b.id, b.positions * 100.0, b.ranges) for b in data.beacons]
    warnings = check_units(beacons).warnings
    assert warnings and all("positions" in w for w in warnings)


@pytest.mark.parametrize(
    "data",
    [
        band_sets.room(),
        band_sets.noise_free(3),
        band_sets.noisy(0.2, dim=3),
        band_sets.noisy(0.2, outliers=0.25),
    ],
    ids=["room", "noise-free-3d", "noisy-3d", "outliers"],
)
def test_no_false_alarm_on_consistent_units(data: band_sets.BandSet) -> None:
    assert check_units(data.beacons, _auto(data.beacons)).warnings == ()
    lo = data.positions.min(axis=0) - 5.0
    hi = data.positions.max(axis=0) + 5.0
    assert check_units(data.beacons, None, (tuple(lo), tuple(hi))).warnings == ()


def test_no_false_alarm_on_plaza1() -> None:
    m = load_measurements(plaza1().ranges)
    assert check_units(m.beacons, 1.0).warnings == ()


def test_a_band_wider_than_the_scene_warns() -> None:
    data = band_sets.room()
    warnings = check_units(data.beacons, 1.0).warnings
    assert len(warnings) == 1 and "wider than a quarter of the scene" in warnings[0]
    assert check_units(data.beacons, 0.3).warnings == ()


def test_extent_and_median_are_reported() -> None:
    p = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 0.0], [0.0, 4.0]])
    check = check_units([BeaconData("b", p, np.array([1.0, 2.0, 3.0, 4.0]))])
    assert check.extent == pytest.approx(5.0)
    assert check.median_range == pytest.approx(2.5)
