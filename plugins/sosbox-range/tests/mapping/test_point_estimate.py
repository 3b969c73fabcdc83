"""The point estimate inside the certified box."""

from __future__ import annotations

import band_sets
import numpy as np
import pytest

from sosbox.plugin_api import ConfigError
from sosbox_range.mapping.point_estimate import estimate_in_box


def _inside(point: tuple[float, ...], lo: np.ndarray, hi: np.ndarray) -> bool:
    p = np.asarray(point)
    return bool(np.all(p >= lo) and np.all(p <= hi))


@pytest.mark.parametrize("dim", [2, 3])
def test_estimate_is_inside_the_box_and_near_the_truth(dim: int) -> None:
    data = band_sets.noisy(sigma=0.2, scale=1.03, dim=dim, n=300)
    for beacon in data.beacons:
        x = np.asarray(data.truth[beacon.id])
        lo, hi = x - np.linspace(0.4, 0.9, dim), x + np.linspace(0.8, 0.3, dim)
        est = estimate_in_box(beacon, lo, hi, 0.4, (0.98, 1.08))
        assert _inside(est.point, lo, hi)
        # Beacon 2 lies off the field, where s and the distance trade off: 0.11-0.13 m.
        assert np.linalg.norm(np.subtract(est.point, x)) < 0.2
        assert 0.98 <= est.scale <= 1.08
        assert est.scale == pytest.approx(1.03, abs=0.01)
        assert est.spread == pytest.approx(0.2, rel=0.2)
        # About 95 % of Gaussian residuals lie within 2 sigma.
        assert 0.88 * est.n <= est.within <= est.n


def test_estimate_is_robust_to_gross_outliers() -> None:
    data = band_sets.noisy(sigma=0.2, n=300, outliers=0.25)
    for beacon in data.beacons:
        x = np.asarray(data.truth[beacon.id])
        est = estimate_in_box(beacon, x - 1.0, x + 1.0, 0.4, (0.9, 1.1))
        assert np.linalg.norm(np.subtract(est.point, x)) < 0.12
        assert est.within < est.n


def test_truth_outside_the_box_leaves_the_estimate_on_its_face() -> None:
    data = band_sets.noisy(sigma=0.05, n=200)
    beacon = data.beacons[0]
    x = np.asarray(data.truth[beacon.id])
    lo, hi = x + np.array([0.5, -1.0]), x + np.array([1.5, 1.0])
    est = estimate_in_box(beacon, lo, hi, 0.1, (0.99, 1.01))
    assert _inside(est.point, lo, hi)
    assert est.point[0] == pytest.approx(lo[0], abs=1e-3)


def test_exact_model_on_noise_free_ranges() -> None:
    data = band_sets.noise_free()
    for beacon in data.beacons:
        x = np.asarray(data.truth[beacon.id])
        lo, hi = x - 0.3, x + 0.5
        est = estimate_in_box(beacon, lo, hi, 0.0)
        assert np.linalg.norm(np.subtract(est.point, x)) < 1e-6
        assert est.scale == 1.0
        est = estimate_in_box(beacon, lo, hi, 1e-5)
        assert est.within == est.n


def test_a_zero_width_axis_is_held() -> None:
    data = band_sets.noisy(sigma=0.1, n=200)
    beacon = data.beacons[0]
    x = np.asarray(data.truth[beacon.id])
    lo, hi = np.array([x[0] - 1.0, x[1] + 0.2]), np.array([x[0] + 1.0, x[1] + 0.2])
    est = estimate_in_box(beacon, lo, hi, 0.2, (1.0, 1.0))
    assert est.point[1] == x[1] + 0.2
    assert est.scale == 1.0
    assert abs(est.point[0] - x[0]) < 0.2


def test_bad_corners_are_refused() -> None:
    beacon = band_sets.noisy().beacons[0]
    with pytest.raises(ConfigError, match="lo must be <= hi"):
        estimate_in_box(beacon, [1.0, 0.0], [0.0, 1.0], 0.1)
    with pytest.raises(ConfigError, match="axes"):
        estimate_in_box(beacon, [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 0.1)
