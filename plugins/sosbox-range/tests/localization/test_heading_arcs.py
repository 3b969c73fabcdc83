"""The headings a box leaves to a range, and the deepest heading, against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from sosbox_range.localization.heading_arcs import (
    Arcs,
    Ranges,
    deepest,
    deepest_heading,
    range_arcs,
)
from sosbox_range.localization.heading_leaves import count_clusters, covering_arc, heading_set

TWO_PI = 2 * np.pi


def _in_arcs(arcs: Arcs, box: int, j: int, theta: float) -> bool:
    if arcs.full[box, j]:
        return True
    start, end = arcs.start[box, j], arcs.end[box, j]
    t = theta % TWO_PI
    return bool(np.any((start <= t) & (t <= end)))


def _meets(
    p: np.ndarray, theta: np.ndarray, b: np.ndarray, delta: np.ndarray, lo: float, hi: float
) -> np.ndarray:
    """Whether each pose (p[k], theta[k]) meets the range: lo <= |p + R(theta) delta - b| <= hi."""
    c, s = np.cos(theta), np.sin(theta)
    g = p + np.column_stack([c * delta[0] - s * delta[1], s * delta[0] + c * delta[1]]) - b
    d = np.hypot(g[:, 0], g[:, 1])
    return (d >= lo) & (d <= hi)


def _random_case(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    beacons = rng.uniform(-20, 20, (n, 2))
    offsets = rng.uniform(-3, 3, (n, 2))
    offsets[rng.random(n) < 0.2] = 0.0  # some ranges without a displacement
    centre = rng.uniform(-10, 10, 2)
    true_theta = rng.uniform(0, TWO_PI)
    c, s = np.cos(true_theta), np.sin(true_theta)
    moved = centre + offsets @ np.array([[c, s], [-s, c]])
    distance = np.linalg.norm(moved - beacons, axis=1) + rng.normal(0, 1.5, n)
    band = rng.uniform(0.2, 1.0, n)
    return beacons, offsets, np.maximum(distance - band, 0.0), distance + band, centre


@pytest.mark.parametrize("seed", range(4))
def test_every_pose_meeting_a_range_has_its_heading_in_the_arcs(seed: int) -> None:
    """Brute force: sample poses in boxes; a pose meeting range j has theta in j's arcs."""
    rng = np.random.default_rng(seed)
    beacons, offsets, band_lo, band_hi, centre = _random_case(rng, 6)
    half = rng.uniform(0.05, 4.0, (5, 2))
    lo, hi = centre - half, centre + half
    arcs = range_arcs(lo, hi, Ranges(beacons, offsets, band_lo, band_hi))
    depth = deepest(arcs)
    partial, checked = 0, 0
    for box in range(lo.shape[0]):
        p = rng.uniform(lo[box], hi[box], (4000, 2))
        theta = rng.uniform(0, TWO_PI, 4000)
        met = np.column_stack(
            [_meets(p, theta, beacons[j], offsets[j], band_lo[j], band_hi[j]) for j in range(6)]
        )
        assert depth[box] >= met.sum(axis=1).max()  # the sweep's depth bounds every pose's count
        for k in np.flatnonzero(met.any(axis=1))[:300]:
            for j in np.flatnonzero(met[k]):
                assert _in_arcs(arcs, box, int(j), float(theta[k]))
                checked += 1
        partial += int(np.sum(~arcs.full[box] & (arcs.start[box] < 7).any(axis=1)))
    assert checked > 100 and partial > 0  # real arcs were tested


def test_the_arcs_of_one_range_in_closed_form() -> None:
    """Beacon at the origin, point (5, 0), Delta = (2, 0): |p + R Delta|^2 = 29 + 20 cos theta."""
    point = np.array([[5.0, 0.0]])
    ranges = Ranges(np.zeros((1, 2)), np.array([[2.0, 0.0]]), np.array([4.0]), np.array([6.0]))
    arcs = range_arcs(point, point, ranges)
    # 16 <= 29 + 20 cos <= 36: cos in [-0.65, 0.35]
    g1, g2 = np.arccos(0.35), np.arccos(-0.65)
    pieces = sorted(
        (float(a), float(b))
        for a, b in zip(arcs.start[0, 0], arcs.end[0, 0], strict=True)
        if a <= TWO_PI
    )
    assert not arcs.full[0, 0]
    assert np.allclose(pieces, [(g1, g2), (TWO_PI - g2, TWO_PI - g1)], atol=1e-8)
    assert pieces[0][0] <= g1 and pieces[0][1] >= g2  # widened outward


@pytest.mark.parametrize("seed", range(3))
def test_at_a_point_the_deepest_heading_is_a_pose_meeting_that_many(seed: int) -> None:
    rng = np.random.default_rng(10 + seed)
    beacons, offsets, band_lo, band_hi, centre = _random_case(rng, 9)
    points = centre + rng.uniform(-2, 2, (200, 2))
    ranges = Ranges(beacons, offsets, band_lo, band_hi)
    depth, heading = deepest_heading(range_arcs(points, points, ranges))
    met = np.column_stack(
        [_meets(points, heading, beacons[j], offsets[j], band_lo[j], band_hi[j]) for j in range(9)]
    ).sum(axis=1)
    assert np.array_equal(met, depth)
    # and no heading of a fine grid meets more
    grid = np.linspace(0, TWO_PI, 721)
    for k in range(0, 200, 20):
        p = np.repeat(points[k : k + 1], grid.size, axis=0)
        most = np.column_stack(
            [_meets(p, grid, beacons[j], offsets[j], band_lo[j], band_hi[j]) for j in range(9)]
        ).sum(axis=1)
        assert most.max() <= depth[k]


def test_heading_set_and_its_covering_arc_across_two_pi() -> None:
    """Two ranges of one box: arcs [6, 2 pi] + [0, 0.5] and [6.1, 2 pi] + [0, 1]."""
    start = np.full((1, 2, 4), 7.5)
    end = np.full((1, 2, 4), 7.0)
    start[0, 0, :2], end[0, 0, :2] = (6.0, 0.0), (TWO_PI, 0.5)
    start[0, 1, :2], end[0, 1, :2] = (6.1, 0.0), (TWO_PI, 1.0)
    arcs = Arcs(np.zeros((1, 2), dtype=bool), start, end)
    assert deepest(arcs)[0] == 2
    both = heading_set(arcs, 2)
    assert np.allclose(sorted(map(tuple, both)), [(0.0, 0.5), (6.1, TWO_PI)])
    assert np.allclose(covering_arc(both), (6.1, 0.5 + TWO_PI))
    assert covering_arc(heading_set(arcs, 3)) is None
    assert np.allclose(covering_arc(np.array([[1.0, 2.0], [3.0, 3.5]])), (1.0, 3.5))


def test_clusters_of_a_grid_and_of_mixed_boxes() -> None:
    cells = np.array([[0, 0], [1, 1], [3, 0], [3, 1], [6, 6]], dtype=float)  # corners join
    assert count_clusters(cells, cells + 1) == 3
    mixed_lo = np.array([[0, 0], [0.5, 0.5], [5, 5]], dtype=float)
    mixed_hi = np.array([[1, 1], [3, 3], [6, 6]], dtype=float)
    assert count_clusters(mixed_lo, mixed_hi) == 2
