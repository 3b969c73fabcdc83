"""The default initial box contains every point consistent with all but b measurements."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sosbox.errors import DataError
from sosbox_range.models.bounds import check_enough_measurements, default_box


def satisfied(points: np.ndarray, pos: np.ndarray, r: np.ndarray, e: float) -> np.ndarray:
    """(P,) number of measurements each point satisfies within the band [r - e, r + e]."""
    d = np.linalg.norm(points[:, None, :] - pos[None], axis=2)
    return np.sum((d <= r + e) & (d >= np.maximum(r - e, 0)), axis=1)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    frac=st.sampled_from([0.0, 0.1, 0.3]),
    e=st.sampled_from([0.5, 2.0]),
)
def test_box_contains_every_point_with_enough_support(seed: int, frac: float, e: float) -> None:
    rng = np.random.default_rng(seed)
    N = 12
    pos = rng.uniform(-10, 10, (N, 2))
    beacon = rng.uniform(-8, 8, 2)
    r = np.linalg.norm(pos - beacon, axis=1) + rng.uniform(-e, e, N)
    n_bad = int(frac * N)
    r[:n_bad] = rng.uniform(0, 30, n_bad)  # gross outliers
    r = np.abs(r)
    b = int(np.floor(frac * N + 1e-9))
    lo, hi = default_box(pos, r, b, e)
    grid = np.stack(np.meshgrid(np.linspace(-45, 45, 181), np.linspace(-45, 45, 181)), -1)
    pts = grid.reshape(-1, 2)
    ok = satisfied(pts, pos, r, e) >= N - b
    inside = np.all((pts >= lo) & (pts <= hi), axis=1)
    assert np.all(inside[ok])
    # the true beacon satisfies every inlier measurement
    assert np.all((beacon >= lo) & (beacon <= hi))


def test_box_is_a_cube_around_the_q_relaxed_intersection() -> None:
    pos = np.array([[0.0, 0.0], [10.0, 0.0]])
    r = np.array([6.0, 6.0])
    lo, hi = default_box(pos, r, 0)
    # x: [10 - 6, 0 + 6] = [4, 6]; y: [-6, 6]; then widened to a 12 x 12 square
    np.testing.assert_allclose(lo, [-1.0, -6.0], atol=1e-4)
    np.testing.assert_allclose(hi, [11.0, 6.0], atol=1e-4)


def test_outlier_budget_uses_the_next_order_statistic() -> None:
    pos = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    r = np.array([1.0, 2.0, 50.0])
    lo0, hi0 = default_box(pos, r, 0)
    lo1, hi1 = default_box(pos, r, 1)
    np.testing.assert_allclose(hi0, [1.0, 1.0], atol=1e-4)  # smallest range bounds it
    np.testing.assert_allclose(hi1, [2.0, 2.0], atol=1e-4)  # one may be an outlier: 2nd
    assert np.all(lo0 < hi0) and np.all(lo1 < hi1)


def test_too_few_measurements_is_a_data_error() -> None:
    check_enough_measurements("a", 3, 0, 2)
    with pytest.raises(DataError, match="too few measurements"):
        check_enough_measurements("a", 2, 0, 2)
    with pytest.raises(DataError, match="1 of them tolerated"):
        check_enough_measurements("a", 4, 1, 3)
