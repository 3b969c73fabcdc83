"""``points_in_boxes``: one vectorised point-in-box test, checked against a brute force."""

from __future__ import annotations

import numpy as np
import pytest

from sosbox.core.box import Box, points_in_boxes


def brute_force(point: list[float], lo: list[float], hi: list[float], tol: float) -> bool:
    return all(a - tol <= x <= b + tol for x, a, b in zip(point, lo, hi, strict=True))


@pytest.mark.parametrize("tol", [0.0, 0.05])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_agrees_with_a_brute_force_loop(dim: int, tol: float) -> None:
    rng = np.random.default_rng(dim)
    lo = rng.uniform(-1.0, 1.0, (25, dim)).round(1)  # coarse grid: many points on faces
    hi = lo + rng.uniform(0.1, 1.0, (25, dim)).round(1)
    points = np.vstack([rng.uniform(-1.5, 2.5, (60, dim)).round(1), lo, hi])
    got = points_in_boxes(points, lo, hi, tol)
    assert got.shape == (points.shape[0], lo.shape[0])
    for i, p in enumerate(points.tolist()):
        for k in range(lo.shape[0]):
            assert got[i, k] == brute_force(p, lo[k].tolist(), hi[k].tolist(), tol)
    assert got.any() and not got.all()


def test_shapes_for_one_point_or_one_box() -> None:
    lo, hi = np.array([[0.0, 0.0], [2.0, 2.0]]), np.array([[1.0, 1.0], [3.0, 3.0]])
    assert points_in_boxes([0.5, 0.5], lo, hi).tolist() == [True, False]
    assert points_in_boxes([[0.5, 0.5], [2.5, 2.0], [9.0, 0.0]], lo[1], hi[1]).tolist() == [
        False,
        True,
        False,
    ]
    one = points_in_boxes([1.0, 1.0], [0.0, 0.0], [1.0, 1.0])
    assert one.shape == () and bool(one)


def test_closed_boxes_and_nan() -> None:
    assert bool(points_in_boxes([0.0, 1.0], [0.0, 0.0], [1.0, 1.0]))  # corners belong
    assert not bool(points_in_boxes([np.nextafter(1.0, 2.0), 0.5], [0.0, 0.0], [1.0, 1.0]))
    assert not bool(points_in_boxes([np.nan, 0.5], [0.0, 0.0], [1.0, 1.0]))


def test_mismatched_shapes_are_refused() -> None:
    with pytest.raises(ValueError, match="3 coordinates, the boxes 2 axes"):
        points_in_boxes([1.0, 2.0, 3.0], [0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="of one shape"):
        points_in_boxes([1.0, 2.0], [[0.0, 0.0]], [1.0, 1.0])


def test_box_contains_uses_it() -> None:
    box = Box((0.0, -1.0), (2.0, 1.0))
    for point, tol in [((1.0, 0.0), 0.0), ((2.0, 1.0), 0.0), ((2.05, 0.0), 0.1), ((2.2, 0), 0.1)]:
        assert box.contains(point, tol) == brute_force(list(point), [0.0, -1.0], [2.0, 1.0], tol)
    with pytest.raises(ValueError, match="coordinates"):
        box.contains((1.0,))
