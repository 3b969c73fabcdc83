"""``sosbox locate --error-bound auto``: the band from residuals at a first run's estimates."""

from __future__ import annotations

import numpy as np
from locate_sets import BEACONS, odometry_of, path_at, range_log, walk

from sosbox_range.localization.anchors import anchors_from_points
from sosbox_range.localization.band import choose_band
from sosbox_range.localization.locate import LocateOptions, locate
from sosbox_range.localization.motion import OdometryBound
from sosbox_range.models.range_models import BoundedError

SIGMA = 0.1  # the ranges' noise: uniform in +-sqrt(3) SIGMA, so every range holds within 0.18 m


def _noisy(seed: int) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, list[str], np.ndarray]]:
    rng = np.random.default_rng(seed)
    times, positions = walk(rng, 41, 0.5, speed=1.0, start=(-3.0, 2.0))
    t, ids, r = range_log(rng, times, positions, 0.1)
    noise = rng.uniform(-np.sqrt(3) * SIGMA, np.sqrt(3) * SIGMA, r.size)
    return times, positions, (t, ids, r + noise)


def test_the_chosen_band_is_about_two_sigma_of_the_noise_and_keeps_the_truth() -> None:
    times, positions, (t, ids, r) = _noisy(3)
    motion = OdometryBound(odometry_of(times, positions), 0.05, 0.05)
    anchors = anchors_from_points(BEACONS)
    options = LocateOptions(BoundedError(1.0), window=1.0, every=0.5)
    band = choose_band(t, ids, r, anchors, motion, options)
    # About 2 sigma of the noise: residuals at fitted points are a little smaller than the
    # noise (the fit absorbs some), the first run's own error widens them.
    assert 2 * SIGMA * 0.6 <= band.value <= 2 * SIGMA * 4, band.how
    assert band.n_residuals > 15 and "residuals" in band.how
    result = locate(
        t, ids, r, anchors, motion, LocateOptions(BoundedError(band.value), window=1.0, every=0.5)
    )
    truth = path_at(times, positions, np.array([e.t for e in result.epochs]))
    held = [e.contains(x) for e, x in zip(result.epochs, truth, strict=True)]
    assert np.mean(held) >= 0.95
