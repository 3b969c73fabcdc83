"""The heading search on known paths: the truth is kept at the edge of every bound."""

from __future__ import annotations

import numpy as np
import pytest
from heading_sets import BEACONS, Poses, edge_poses, ranges_at

from sosbox.plugin_api import Settings
from sosbox_range.localization.epoch_search import search_epoch
from sosbox_range.localization.epochs import Anchor, epochs_of
from sosbox_range.localization.heading_search import (
    HeadingBox,
    heading_epochs_of,
    heading_search,
    pose_counts,
)
from sosbox_range.localization.motion import OdometryBound
from sosbox_range.localization.relative_odometry import RelativeOdometry
from sosbox_range.models.range_models import BoundedError

ANCHORS = {b: Anchor(p) for b, p in BEACONS.items()}
TWO_PI = 2 * np.pi


def _heading_inside(box: HeadingBox, theta: float) -> bool:
    assert box.heading is not None
    start, end = box.heading
    return (theta - start) % TWO_PI <= end - start + 1e-12


def _setup(
    seed: int, errors: tuple[float, float, float], range_error: float
) -> tuple[Poses, RelativeOdometry, tuple[np.ndarray, list[str], np.ndarray]]:
    rng = np.random.default_rng(seed)
    poses = edge_poses(rng, 301, 0.1, errors, turn=0.1)
    a, k, w = errors
    # the heading-free bound holds too: the distances are off by at most 0.99 a <= 0.1 per metre
    model = RelativeOdometry(OdometryBound(poses.odometry, 0.1, 0.2), a, 1e-6, k, w)
    return poses, model, ranges_at(rng, poses, 3, range_error)


@pytest.mark.parametrize(
    ("errors", "seed"), [((0.1, 0.1, 0.01), 0), ((0.05, 0.3, 0.05), 1), ((0.0, 0.0, 0.0), 2)]
)
def test_truth_and_its_heading_are_inside_with_every_error_at_its_edge(
    errors: tuple[float, float, float], seed: int
) -> None:
    """Ranges off by 0.99 E, odometry off by 0.99 of its bound: nothing excludes the truth."""
    poses, model, (t, ids, r) = _setup(seed, errors, 0.99 * 0.5)
    at = t[::8]
    epochs = heading_epochs_of(t, ids, r, ANCHORS, model, 0.5, 2.0, at)
    for epoch in epochs:
        i = int(np.searchsorted(poses.t, epoch.t))
        truth, theta = poses.xy[i], poses.heading[i]
        assert pose_counts(epoch, truth[None], np.array([theta]))[0] == 0  # the truth meets all
        box = heading_search(epoch, 0.05, 1.0)
        assert box.lo is not None and box.hi is not None
        assert np.all(np.asarray(box.lo) <= truth) and np.all(truth <= np.asarray(box.hi))
        assert _heading_inside(box, float(theta))


def test_the_box_holds_every_pose_a_brute_force_grid_finds_within_the_budget() -> None:
    poses, model, (t, ids, r) = _setup(3, (0.1, 0.1, 0.01), 0.4)
    r[5] += 6.0  # one wrong range
    epoch = heading_epochs_of(t, ids, r, ANCHORS, model, 0.5, 2.0, t[10:11])[0]
    box = heading_search(epoch, 0.02, None, outlier_fraction=1.5 / len(epoch))
    assert box.tolerated == 1 and box.lo is not None and box.hi is not None
    i = int(np.searchsorted(poses.t, epoch.t))
    xs = poses.xy[i, 0] + np.linspace(-3, 3, 61)
    ys = poses.xy[i, 1] + np.linspace(-3, 3, 61)
    headings = np.linspace(0, TWO_PI, 181)[:-1]
    gx, gy, gt = np.meshgrid(xs, ys, headings, indexing="ij")
    points = np.column_stack([gx.ravel(), gy.ravel()])
    kept = pose_counts(epoch, points, gt.ravel()) <= box.tolerated
    assert kept.sum() > 50
    inside = np.all((points[kept] >= box.lo) & (points[kept] <= box.hi), axis=1)
    assert inside.all()
    assert all(_heading_inside(box, float(theta)) for theta in gt.ravel()[kept])
    # and the box is not much larger than what the grid finds (the leaves are 0.02 m^2)
    found = np.prod(points[kept].max(axis=0) - points[kept].min(axis=0))
    assert np.prod(np.subtract(box.hi, box.lo)) < 2.0 * found + 1.0


def test_heading_boxes_are_smaller_than_heading_free_ones() -> None:
    _, model, (t, ids, r) = _setup(4, (0.1, 0.1, 0.01), 0.3)
    at = t[20:-20:15]
    heading = [
        heading_search(e, 0.05, 1.0)
        for e in heading_epochs_of(t, ids, r, ANCHORS, model, 0.5, 3.0, at)
    ]
    free = [
        search_epoch(e, BoundedError(0.5), Settings(min_size=0.05), 1.0)
        for e in epochs_of(t, ids, r, ANCHORS, model.motion, 3.0, at)
    ]
    area = [
        np.prod(np.subtract(b.hi, b.lo)) for b in heading if b.lo is not None and b.hi is not None
    ]
    free_area = [
        np.prod(np.subtract(b.hi, b.lo)) for b in free if b.lo is not None and b.hi is not None
    ]
    assert len(area) == len(free_area) == at.size
    assert np.median(area) < 0.5 * np.median(free_area)


def test_too_few_ranges_and_an_empty_epoch() -> None:
    _, model, (t, ids, r) = _setup(5, (0.1, 0.1, 0.01), 0.3)
    few = heading_epochs_of(t[:2], ids[:2], r[:2], ANCHORS, model, 0.5, 3.0, t[:1])[0]
    assert heading_search(few, 0.05, 1.0).status == "too_few"
    wrong = heading_epochs_of(t, ids, r * 3 + 50, ANCHORS, model, 0.1, 1.0, t[30:31])[0]
    box = heading_search(wrong, 0.05, None, outlier_fraction=0.0)
    assert box.status == "empty" and box.lo is None and box.heading is None
