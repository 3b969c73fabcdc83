"""The odometry's displacement in the robot's frame and its error bound (heading model)."""

from __future__ import annotations

import numpy as np
import pytest
from heading_sets import edge_poses

from sosbox.plugin_api import ConfigError
from sosbox_range.io.odometry import Odometry
from sosbox_range.localization.motion import OdometryBound
from sosbox_range.localization.relative_odometry import RelativeOdometry


def _square() -> Odometry:
    """1 m along x, turn left 90 degrees, 2 m, turn left, 1 m: steps 1 s apart."""
    t = np.arange(4.0)
    return Odometry(
        t,
        np.array([0.0, 1.0, 2.0, 1.0]),
        np.array([0.0, np.pi / 2, np.pi / 2, 0.0]),
        "square",
    )


def test_displacement_of_a_square_in_the_frame_of_each_start() -> None:
    model = RelativeOdometry(OdometryBound(_square(), 10.0, 10.0))
    delta, _ = model.displacement(0.0, np.array([1.0, 2.0, 3.0]))
    # move along the heading, then turn: (1, 0), then 2 m along +y, then 1 m along -x
    assert np.allclose(delta, [[1, 0], [1, 2], [0, 2]], atol=1e-12)
    delta, _ = model.displacement(1.0, np.array([0.0, 3.0]))
    # heading at t = 1 is 90 degrees: the world's (-1, 0) is the robot's (0, 1)
    assert np.allclose(delta, [[0, 1], [2, 1]], atol=1e-12)
    delta, _ = model.displacement(2.5, np.array([2.5]))  # inside a step: linear
    assert np.allclose(delta, [[0, 0]], atol=1e-12)


def test_bound_is_per_metre_floor_and_heading_terms_times_the_distance() -> None:
    model = RelativeOdometry(OdometryBound(_square(), 10.0, 10.0), 0.1, 0.2, 0.05, 0.01)
    _, bound = model.displacement(0.0, np.array([0.0, 1.0, 2.0, 3.0]))
    travelled = np.array([0.0, 1.0, 3.0, 4.0])
    turned = np.array([0.0, np.pi / 2, np.pi, np.pi])
    expected = 0.1 * travelled + 0.2 + travelled * (0.05 * turned + 0.01 * np.arange(4.0))
    assert np.all(bound >= expected)
    assert np.allclose(bound, expected, rtol=1e-9, atol=1e-9)


def test_a_range_keeps_the_heading_free_disc_where_it_is_smaller() -> None:
    turns_later = Odometry(np.arange(4.0), np.array([0, 1, 2, 1.0]), np.array([0, 0, 3, 0.0]), "")
    heading_free = OdometryBound(turns_later, 0.1, 0.2)
    model = RelativeOdometry(heading_free, 0.1, 0.2, turn_error=2.0)
    delta, bound = model.displacement(0.0, np.array([1.0, 3.0]))
    # at t = 1 no turn yet: the heading model's 0.3 m + 0.01 rad/s x 1 s x 1 m; by t = 3 it
    # turned 3 rad: the disc's 4.6 m
    assert np.allclose(bound, [0.31, 1.1 * 4 + 0.2])
    assert np.allclose(delta[0], [1, 0]) and np.all(delta[1] == 0)


def test_outside_the_odometry_nothing_is_known() -> None:
    model = RelativeOdometry(OdometryBound(_square()))
    delta, bound = model.displacement(1.0, np.array([-1.0, 5.0]))
    assert np.all(np.isinf(bound)) and np.all(delta == 0)


def test_odometry_without_headings_is_refused() -> None:
    odometry = Odometry(np.arange(3.0), np.ones(3), None, "no-turns")
    with pytest.raises(ConfigError, match="no heading changes"):
        RelativeOdometry(OdometryBound(odometry))
    with pytest.raises(ConfigError, match="turn error"):
        RelativeOdometry(OdometryBound(_square()), turn_error=-1.0)


@pytest.mark.parametrize(("errors", "seed"), [((0.1, 0.1, 0.01), 0), ((0.0, 0.3, 0.05), 1)])
def test_bound_holds_for_odometry_errors_at_its_edge(
    errors: tuple[float, float, float], seed: int
) -> None:
    """True displacement within the bound between every pair of step ends, and close to it."""
    rng = np.random.default_rng(seed)
    poses = edge_poses(rng, 150, 0.2, errors, turn=0.2)
    a, k, w = errors
    model = RelativeOdometry(OdometryBound(poses.odometry, 10.0, 10.0), a, 1e-9, k, w)
    worst = 0.0
    for i in range(0, poses.t.size, 7):
        delta, bound = model.displacement(float(poses.t[i]), poses.t)
        c, s = np.cos(poses.heading[i]), np.sin(poses.heading[i])
        rotated = np.column_stack(
            [c * delta[:, 0] - s * delta[:, 1], s * delta[:, 0] + c * delta[:, 1]]
        )
        error = np.linalg.norm(poses.xy - poses.xy[i] - rotated, axis=1)
        assert np.all(error <= bound)
        worst = max(worst, float(np.max(error / bound)))
    assert worst > 0.9  # the errors reach the bound: the check is not vacuous
