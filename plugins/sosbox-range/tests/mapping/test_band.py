"""The band chosen from the data: robust spread, own fit, surveyed beacons, floors."""

from __future__ import annotations

import band_sets
import numpy as np
import pytest

from sosbox_range.io.measurements import BeaconData, load_measurements, load_truth, plaza1
from sosbox_range.mapping.band import (
    BAND_FACTOR,
    REL_FLOOR,
    band_from_fit,
    band_from_surveyed,
    fit_beacon,
    mad_sigma,
    range_resolution,
    robust_sigma,
)


def test_robust_sigma_of_a_gaussian_sample() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 0.7, 20_000)
    assert robust_sigma(x) == pytest.approx(0.7, rel=0.03)
    assert mad_sigma(x) == pytest.approx(0.7, rel=0.03)


def test_robust_sigma_resists_a_quarter_of_far_outliers_where_the_mad_does_not() -> None:
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.normal(0.0, 1.0, 15_000), rng.uniform(10.0, 50.0, 5_000)])
    assert robust_sigma(x) == pytest.approx(1.0, rel=0.06)
    # The MAD's median falls on the inliers' 2/3 quantile: 1.4826 * 0.967 = 1.43.
    assert mad_sigma(x) > 1.3


@pytest.mark.parametrize("dim", [2, 3])
def test_own_fit_recovers_a_known_sigma_and_scale(dim: int) -> None:
    data = band_sets.noisy(sigma=0.2, scale=1.05, dim=dim, n=400)
    for beacon in data.beacons:
        band = band_from_fit(beacon)
        assert band.sigma == pytest.approx(0.2, rel=0.15)
        assert abs(band.centre) < 0.05
        assert band.error_bound == pytest.approx(BAND_FACTOR * band.sigma + abs(band.centre))
        assert band.scales[beacon.id] == pytest.approx(1.05, abs=0.02)
        assert band.source == "fit"


def test_own_fit_lands_near_the_beacon() -> None:
    data = band_sets.noisy(sigma=0.2, n=400)
    for beacon in data.beacons:
        fit = fit_beacon(beacon)
        assert np.linalg.norm(np.subtract(fit.x, data.truth[beacon.id])) < 0.3


def test_surveyed_band_recovers_a_known_sigma_and_scale() -> None:
    data = band_sets.noisy(sigma=0.3, scale=0.9, n=400)
    band = band_from_surveyed(data.beacons, data.truth)
    assert band.sigma == pytest.approx(0.3, rel=0.1)
    assert band.n_residuals == sum(len(b) for b in data.beacons)
    assert all(s == pytest.approx(0.9, abs=0.01) for s in band.scales.values())
    assert "surveyed" in band.how


def test_surveyed_band_needs_a_surveyed_beacon() -> None:
    from sosbox.plugin_api import DataError

    data = band_sets.noisy()
    with pytest.raises(DataError, match="no surveyed beacon"):
        band_from_surveyed(data.beacons, {"elsewhere": (0.0, 0.0)})


@pytest.mark.parametrize("dim", [2, 3])
def test_noise_free_data_get_the_relative_floor(dim: int) -> None:
    for beacon in band_sets.noise_free(dim).beacons:
        band = band_from_fit(beacon)
        floor = REL_FLOOR * float(np.max(beacon.ranges))
        assert band.error_bound == pytest.approx(floor)
        assert band.error_bound > 0
        assert BAND_FACTOR * band.sigma <= floor
        assert "floored" in band.how


def test_quantised_ranges_get_the_quantum_as_floor() -> None:
    data = band_sets.quantised(band_sets.noise_free(), 0.05)
    for beacon in data.beacons:
        band = band_from_fit(beacon)
        assert band.resolution == pytest.approx(0.05)
        # Rounding errors are uniform on [-q/2, q/2]: sigma q / sqrt(12) and 2 sigma < q.
        assert band.error_bound == pytest.approx(0.05)
        assert band.error_bound >= np.max(
            np.abs(
                beacon.ranges
                - np.linalg.norm(beacon.positions - np.asarray(data.truth[beacon.id]), axis=1)
            )
        )


def test_range_resolution_reads_decimals_digits_and_steps() -> None:
    rng = np.random.default_rng(2)
    raw = rng.uniform(0.5, 40.0, 300)
    assert range_resolution(raw) == 0.0
    fixed = np.array([float(f"{v:.2f}") for v in raw])
    assert range_resolution(fixed) == pytest.approx(0.01)
    significant = np.array([float(f"{v:.4g}") for v in raw])
    assert range_resolution(significant) == pytest.approx(0.01)  # 4 digits of ranges < 100
    steps = np.round(raw * 256) / 256
    assert range_resolution(steps) == pytest.approx(1 / 256)


def test_a_quarter_of_gross_outliers_moves_the_band_little() -> None:
    clean = band_sets.noisy(sigma=0.2, n=400)
    dirty = band_sets.noisy(sigma=0.2, n=400, outliers=0.25)
    for a, b in zip(clean.beacons, dirty.beacons, strict=True):
        assert band_from_fit(b).error_bound == pytest.approx(band_from_fit(a).error_bound, rel=0.2)


def test_indoor_room_band_is_about_twice_its_noise() -> None:
    data = band_sets.room(sigma=0.1)
    for beacon in data.beacons:
        assert band_from_fit(beacon).sigma == pytest.approx(0.1, rel=0.25)


def test_plaza1_own_fit_band_agrees_with_the_surveyed_one() -> None:
    dataset = plaza1()
    m = load_measurements(dataset.ranges)
    truth = load_truth(dataset.beacons)
    for beacon in m.beacons:
        own = band_from_fit(beacon)
        surveyed = band_from_surveyed([beacon], truth)
        assert own.error_bound == pytest.approx(surveyed.error_bound, rel=0.1)
        assert own.scales[beacon.id] == pytest.approx(surveyed.scales[beacon.id], abs=0.01)


def test_no_scale_interval_fits_the_position_only() -> None:
    data = band_sets.noisy(sigma=0.1, n=200)
    beacon = data.beacons[0]
    band = band_from_fit(beacon, scale_interval=None)
    assert band.scales == {beacon.id: 1.0}
    assert band.sigma == pytest.approx(0.1, rel=0.2)


def test_band_to_dict_says_how() -> None:
    beacon = BeaconData(
        "b",
        np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0], [4.0, 4.0]] * 6),
        np.full(24, 2.0 * np.sqrt(2.0)),
    )
    d = band_from_fit(beacon).to_dict()
    assert d["value"] > 0 and d["source"] == "fit" and "E =" in d["how"]
