"""The tube contraction: sound on random boxes around a true path, exact on hand-made cases."""

from __future__ import annotations

import numpy as np
import pytest
from locate_sets import path_at, walk

from sosbox_range.localization.motion import SpeedBound
from sosbox_range.localization.tube import contract_tube

NAN = np.nan


@pytest.mark.parametrize("seed", range(6))
def test_boxes_holding_the_truth_still_hold_it_and_never_grow(seed: int) -> None:
    rng = np.random.default_rng(seed)
    times, positions = walk(rng, 80, 0.5, speed=1.0)
    t = np.sort(rng.uniform(0, float(times[-1]), 60))
    truth = path_at(times, positions, t)
    lo = truth - rng.exponential(2.0, truth.shape)
    hi = truth + rng.exponential(2.0, truth.shape)
    missing = rng.random(t.size) < 0.2
    lo[missing], hi[missing] = NAN, NAN
    new_lo, new_hi, contradicted, sweeps = contract_tube(t, lo, hi, SpeedBound(1.0))
    assert not contradicted.any()
    assert 1 <= sweeps <= 20
    kept = ~np.isnan(new_lo).any(axis=1)
    assert kept[~missing].all()  # a box of its own stays a box
    assert np.all(new_lo[kept] <= truth[kept]) and np.all(truth[kept] <= new_hi[kept])
    assert np.all(new_lo[~missing] >= lo[~missing]) and np.all(new_hi[~missing] <= hi[~missing])
    assert np.sum(new_hi[~missing] - new_lo[~missing]) < np.sum(hi[~missing] - lo[~missing])
    if kept[missing].any():  # a box from the neighbours only: within the motion of one
        assert np.all(np.isfinite(new_lo[missing & kept]))


def test_hand_computed_three_epochs() -> None:
    """Speed 1, times 0, 1, 2; x: [0,4], [3,10], [1,5] -> [2,4], [3,5], [2,5]; y stays [0,1]."""
    lo = np.array([[0.0, 0.0], [3.0, 0.0], [1.0, 0.0]])
    hi = np.array([[4.0, 1.0], [10.0, 1.0], [5.0, 1.0]])
    new_lo, new_hi, contradicted, sweeps = contract_tube([0.0, 1.0, 2.0], lo, hi, SpeedBound(1.0))
    expected_lo = np.array([[2.0, 0.0], [3.0, 0.0], [2.0, 0.0]])
    expected_hi = np.array([[4.0, 1.0], [5.0, 1.0], [5.0, 1.0]])
    np.testing.assert_allclose(new_lo, expected_lo, rtol=0, atol=1e-12)
    np.testing.assert_allclose(new_hi, expected_hi, rtol=0, atol=1e-12)
    assert np.all(new_lo <= expected_lo) and np.all(new_hi >= expected_hi)  # rounded outward
    assert not contradicted.any()
    assert sweeps == 2  # the second sweep changes nothing


def test_an_epoch_without_a_box_gets_its_neighbours_moved_by_the_motion() -> None:
    """x: [0,4], none, [1,5] at 0, 1, 2, speed 1: the middle is [-1,5] & [0,6] = [0,5]."""
    lo = np.array([[0.0, 0.0], [NAN, NAN], [1.0, 0.0]])
    hi = np.array([[4.0, 1.0], [NAN, NAN], [5.0, 1.0]])
    new_lo, new_hi, contradicted, _ = contract_tube([0.0, 1.0, 2.0], lo, hi, SpeedBound(1.0))
    np.testing.assert_allclose(new_lo, [[0, 0], [0, -1], [1, 0]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(new_hi, [[4, 1], [5, 2], [5, 1]], rtol=0, atol=1e-12)
    assert not contradicted.any()


def test_no_box_anywhere_stays_unbounded() -> None:
    lo = hi = np.full((3, 2), NAN)
    new_lo, new_hi, contradicted, _ = contract_tube([0.0, 1.0, 2.0], lo, hi, SpeedBound(1.0))
    assert np.isnan(new_lo).all() and np.isnan(new_hi).all() and not contradicted.any()


def test_a_box_missing_the_truth_is_contradicted_and_nothing_crosses_it() -> None:
    """The middle box lies 20 m from the truth; its neighbours' moved boxes cannot meet it."""
    lo = np.array([[0.0, 0.0], [20.0, 20.0], [1.0, 0.0]])
    hi = np.array([[2.0, 2.0], [22.0, 22.0], [3.0, 2.0]])
    new_lo, new_hi, contradicted, _ = contract_tube([0.0, 1.0, 2.0], lo, hi, SpeedBound(1.0))
    assert contradicted.tolist() == [False, True, False]
    np.testing.assert_array_equal(new_lo, lo)  # the contradicted one keeps its own box,
    np.testing.assert_array_equal(new_hi, hi)  # and its neighbours are not contracted across it


@pytest.mark.parametrize("seed", range(4))
def test_one_bad_box_among_random_good_ones(seed: int) -> None:
    """Every box holds the truth but one, far away: an epoch next to it is contradicted and every
    box that held the truth still holds it."""
    rng = np.random.default_rng(100 + seed)
    times, positions = walk(rng, 60, 0.5, speed=1.0)
    t = np.linspace(0, float(times[-1]), 30)
    truth = path_at(times, positions, t)
    lo, hi = truth - rng.uniform(0.5, 3, truth.shape), truth + rng.uniform(0.5, 3, truth.shape)
    bad = int(rng.integers(1, t.size - 1))
    lo[bad], hi[bad] = truth[bad] + 50.0, truth[bad] + 52.0
    new_lo, new_hi, contradicted, _ = contract_tube(t, lo, hi, SpeedBound(1.0))
    assert contradicted[bad - 1 : bad + 2].any()
    good = np.arange(t.size) != bad
    assert np.all(new_lo[good] <= truth[good]) and np.all(truth[good] <= new_hi[good])
    assert np.all(new_lo >= lo) and np.all(new_hi <= hi)
