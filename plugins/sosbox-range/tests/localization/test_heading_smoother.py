"""The pose smoother on known paths: exact data give the truth back, noise is averaged out."""

from __future__ import annotations

import numpy as np
from heading_sets import BEACONS, edge_poses, ranges_at

from sosbox_range.localization.heading_smoother import smooth_poses, start_headings
from sosbox_range.localization.motion import OdometryBound
from sosbox_range.localization.relative_odometry import RelativeOdometry

TWO_PI = 2 * np.pi


def _wrapped(a: np.ndarray) -> np.ndarray:
    return np.abs((a + np.pi) % TWO_PI - np.pi)


def _case(seed: int, range_error: float, errors: tuple[float, float, float]) -> tuple:
    rng = np.random.default_rng(seed)
    poses = edge_poses(rng, 401, 0.1, errors, fraction=0.5, turn=0.08)
    model = RelativeOdometry(OdometryBound(poses.odometry), *(errors[0], 0.05, *errors[1:]))
    t, ids, r = ranges_at(rng, poses, 2, 0.0)
    r = r + rng.uniform(-range_error, range_error, r.size)
    beacons = np.array([BEACONS[b] for b in ids], dtype=np.float64)
    at = t[::2]
    index = np.searchsorted(poses.t, at)
    return rng, poses, model, (t, r, beacons, np.zeros(t.size)), at, index


def test_exact_ranges_and_odometry_give_the_true_poses_back() -> None:
    rng, poses, model, ranges, at, index = _case(0, 0.0, (0.0, 0.0, 0.0))
    truth = poses.xy[index]
    start = truth + rng.uniform(-1.5, 1.5, truth.shape)
    big = np.full_like(truth, 50.0)
    xy, heading = smooth_poses(at, truth - big, truth + big, start, ranges, model, 0.5)
    assert np.max(np.linalg.norm(xy - truth, axis=1)) < 1e-6
    assert np.max(_wrapped(heading - poses.heading[index])) < 1e-6


def test_noisy_ranges_are_averaged_and_the_boxes_are_respected() -> None:
    rng, poses, model, ranges, at, index = _case(1, 0.5, (0.05, 0.05, 0.01))
    truth = poses.xy[index]
    start = truth + rng.uniform(-1.0, 1.0, truth.shape)
    lo, hi = truth - rng.uniform(0.3, 2.0, truth.shape), truth + rng.uniform(0.3, 2.0, truth.shape)
    xy, heading = smooth_poses(at, lo, hi, start, ranges, model, 0.5)
    assert np.all((xy >= lo) & (xy <= hi))
    error = np.sqrt(np.mean(np.sum((xy - truth) ** 2, axis=1)))
    start_error = np.sqrt(np.mean(np.sum((np.clip(start, lo, hi) - truth) ** 2, axis=1)))
    assert error < 0.2 < start_error  # ranges off by up to 0.5 m, start off by up to 1.4 m
    assert np.median(_wrapped(heading - poses.heading[index])) < 0.05


def test_start_headings_rotate_the_odometry_onto_the_positions() -> None:
    _, poses, model, _, at, index = _case(2, 0.0, (0.0, 0.0, 0.0))
    guess = start_headings(at, poses.xy[index], model, 3.0)
    assert np.max(_wrapped(guess - poses.heading[index])) < 1e-6
