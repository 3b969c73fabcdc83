"""Motion bounds against a synthetic path's true displacements (brute force over time pairs)."""

from __future__ import annotations

import numpy as np
import pytest
from locate_sets import odometry_of, path_at, walk

from sosbox.plugin_api import ConfigError
from sosbox_range.localization.motion import OdometryBound, SpeedBound


def _pairs(rng: np.random.Generator, span: float, n: int) -> np.ndarray:
    """Random times inside ``[0, span]`` plus the path's own sample times."""
    return np.sort(np.r_[rng.uniform(0, span, n), np.arange(0, span + 0.01, 0.5)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_speed_bound_covers_every_true_displacement(seed: int) -> None:
    rng = np.random.default_rng(seed)
    times, positions = walk(rng, 121, 0.5, speed=1.5)
    tau = _pairs(rng, float(times[-1]), 150)
    where = path_at(times, positions, tau)
    bound = SpeedBound(1.5)
    tight = 0.0
    for k, t0 in enumerate(tau):
        true = np.linalg.norm(where - where[k], axis=1)
        radius = bound.radius(float(t0), tau)
        assert np.all(radius + 1e-9 >= true)
        tight = max(tight, float(np.max(true / np.maximum(radius, 1e-12))))
    assert tight > 0.99  # the walk reaches the bound: the check is not vacuous


@pytest.mark.parametrize(("per_metre", "seed"), [(0.0, 3), (0.1, 4), (0.3, 5)])
def test_odometry_bound_covers_every_true_displacement_at_the_edge(
    per_metre: float, seed: int
) -> None:
    """Odometry short by the whole per-metre error: ``L_true = (1 + a) L``, floor tiny."""
    rng = np.random.default_rng(seed)
    times, positions = walk(rng, 101, 1.0, speed=1.2)
    odometry = odometry_of(times, positions, 1 / (1 + per_metre))
    bound = OdometryBound(odometry, per_metre, 1e-9)
    tau = _pairs(rng, float(times[-1]), 150)
    where = path_at(times, positions, tau)
    tight = 0.0
    for k, t0 in enumerate(tau):
        true = np.linalg.norm(where - where[k], axis=1)
        radius = bound.radius(float(t0), tau)
        assert np.all(np.isfinite(radius))
        assert np.all(radius >= true)
        tight = max(tight, float(np.max(true / np.maximum(radius, 1e-12))))
    assert tight > 0.99


def test_odometry_bound_is_exactly_one_plus_a_times_the_distance_plus_b() -> None:
    times = np.array([0.0, 1.0, 2.0, 4.0])
    positions = np.array([[0, 0], [1, 0], [1, 2], [4, 6]], dtype=np.float64)  # steps 1, 2, 5
    bound = OdometryBound(odometry_of(times, positions), 0.1, 0.2)
    got = bound.radius(0.5, np.array([0.5, 1.0, 1.5, 3.0, 4.0]))
    travelled = np.array([0.0, 0.5, 1.5, 5.0, 7.5])  # linear inside a step
    np.testing.assert_allclose(got, 1.1 * travelled + 0.2, rtol=1e-14)


def test_odometry_bound_is_infinite_outside_the_odometrys_span() -> None:
    rng = np.random.default_rng(6)
    times, positions = walk(rng, 11, 1.0, speed=1.0)
    times = times + 5.0  # span [5, 15]
    bound = OdometryBound(odometry_of(times, positions))
    inside = bound.radius(10.0, np.array([5.0, 10.0, 15.0]))
    assert np.all(np.isfinite(inside))
    out = bound.radius(10.0, np.array([4.999, 15.001, -1e9, 1e9]))
    assert np.all(np.isinf(out)) and np.all(out > 0)
    assert np.all(np.isinf(bound.radius(4.0, np.array([5.0, 10.0]))))  # t0 itself outside
    assert np.all(np.isinf(bound.radius(16.0, np.array([15.0]))))


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_motion_bounds_refuse_negative_or_non_finite_settings(bad: float) -> None:
    times, positions = walk(np.random.default_rng(7), 5, 1.0, speed=1.0)
    with pytest.raises(ConfigError):
        SpeedBound(bad)
    with pytest.raises(ConfigError):
        OdometryBound(odometry_of(times, positions), bad, 0.1)
    with pytest.raises(ConfigError):
        OdometryBound(odometry_of(times, positions), 0.1, bad)
