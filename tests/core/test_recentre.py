"""``sosbox.core.recentre``: exact moves to local coordinates and outward moves back.

The expectations are exact rational arithmetic (``Fraction``), not floats.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from sosbox.core.box import Box
from sosbox.core.recentre import (
    exact_origin,
    recentre,
    shift_outward,
    shift_parameters,
)
from sosbox.engine.result import Cluster, SearchResult, SearchStats

OFFSETS = {
    "utm": np.array([5.0e5 + 0.3183, 4.2e6 - 0.727]),
    "ecef": np.array([-3.7e6 + 0.1, 6.0e6 + 0.41]),
    "mixed": np.array([6.378e6 + 0.9, -12.5]),
}
#: ``(px, py, r, e)``: the positions move with the axes, the range and bound do not.
AXES = (0, 1, None, None)


def far_data(offset: np.ndarray, n: int = 60, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pos = offset + rng.uniform(-40.0, 40.0, (n, 2))
    r = rng.uniform(1.0, 60.0, n)
    return np.column_stack([pos, r, np.full(n, 0.25)])


def box_around(offset: np.ndarray, half: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    return offset - half, offset + half


@pytest.mark.parametrize("name", sorted(OFFSETS))
def test_the_origin_moves_every_coordinate_exactly(name: str) -> None:
    theta = far_data(OFFSETS[name])
    lo, hi = box_around(OFFSETS[name])
    origin = exact_origin(theta, AXES, lo, hi)
    moved = shift_parameters(theta, AXES, origin)
    for row, new in zip(theta, moved, strict=True):
        for j, axis in enumerate(AXES):
            want = Fraction(row[j]) - (Fraction(origin[axis]) if axis is not None else 0)
            assert Fraction(new[j]) == want
    # Near the centre: within one unit (the largest ulp of the coordinates).
    unit = np.max(np.spacing(np.abs(theta[:, :2])))
    assert np.all(np.abs(origin - (lo + hi) / 2) <= unit)
    assert np.all(np.abs(moved[:, :2]) < 100.0)


def test_no_move_when_it_could_not_be_exact() -> None:
    """Coordinates from 1e-3 to 6e6: no origin near the centre moves both exactly."""
    theta = np.array([[1.0e-3, 0.5, 2.0, 0.1], [6.0e6, 0.25, 3.0, 0.1]])
    origin = exact_origin(theta, AXES, [0.0, 0.0], [6.0e6, 1.0])
    assert not np.any(origin)
    assert np.array_equal(shift_parameters(theta, AXES, origin), theta)


def test_no_move_without_coordinate_parameters_or_with_a_non_finite_centre() -> None:
    theta = far_data(OFFSETS["utm"])
    assert not np.any(exact_origin(theta, (None,) * 4, [0.0, 0.0], [1.0, 1.0]))
    assert not np.any(exact_origin(theta, AXES, [-1e308, -1e308], [1e308, np.inf]))


def test_several_columns_may_share_an_axis() -> None:
    """A family with two points per measurement: ``(ax, ay, bx, by)``."""
    rng = np.random.default_rng(5)
    theta = OFFSETS["ecef"][[0, 1, 0, 1]] + rng.uniform(-9.0, 9.0, (20, 4))
    axes = (0, 1, 0, 1)
    origin = exact_origin(theta, axes, OFFSETS["ecef"] - 10, OFFSETS["ecef"] + 10)
    assert np.all(origin)
    moved = shift_parameters(theta, axes, origin)
    for j, axis in enumerate(axes):
        for a, b in zip(theta[:, j], moved[:, j], strict=True):
            assert Fraction(b) == Fraction(a) - Fraction(origin[axis])


def test_bad_axes_are_refused() -> None:
    theta = far_data(OFFSETS["utm"])
    with pytest.raises(ValueError, match="axes has 3 entries"):
        exact_origin(theta, (0, 1, None), [0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match=r"outside 0\.\.1"):
        shift_parameters(theta, (0, 2, None, None), [1.0, 1.0])


@pytest.mark.parametrize("name", sorted(OFFSETS))
def test_outward_shift_keeps_every_point_of_the_exact_translate(name: str) -> None:
    rng = np.random.default_rng(11)
    lo = rng.uniform(-50.0, 50.0, (40, 2))
    hi = lo + rng.uniform(1e-9, 1.0, (40, 2))
    o = OFFSETS[name]
    new_lo, new_hi = shift_outward(lo, hi, o)
    for k in range(lo.shape[0]):
        for j in range(2):
            exact_lo = Fraction(lo[k, j]) + Fraction(o[j])
            exact_hi = Fraction(hi[k, j]) + Fraction(o[j])
            assert Fraction(new_lo[k, j]) <= exact_lo
            assert Fraction(new_hi[k, j]) >= exact_hi
            # ... and only just: at most two ulps outward.
            ulp = Fraction(float(np.spacing(abs(new_lo[k, j]))))
            assert exact_lo - Fraction(new_lo[k, j]) <= 2 * ulp


def test_a_zero_offset_changes_nothing() -> None:
    lo, hi = np.array([0.1, 0.2]), np.array([0.3, 0.4])
    new_lo, new_hi = shift_outward(lo, hi, [0.0, -0.0])
    assert np.array_equal(new_lo, lo) and np.array_equal(new_hi, hi)


def test_recentre_round_trip_contains_the_original_box() -> None:
    o = OFFSETS["utm"]
    theta = far_data(o)
    lo, hi = box_around(o)
    local = recentre(theta, AXES, lo, hi)
    assert local.moved
    assert np.array_equal(local.parameters, shift_parameters(theta, AXES, local.origin))
    for j in range(2):  # the local box holds every point of [lo, hi] - origin
        assert Fraction(local.lo[j]) <= Fraction(lo[j]) - Fraction(local.origin[j])
        assert Fraction(local.hi[j]) >= Fraction(hi[j]) - Fraction(local.origin[j])
    back_lo, back_hi = local.back(local.lo, local.hi)
    assert np.all(back_lo <= lo) and np.all(back_hi >= hi)


def test_compatible_with_search_result_translated() -> None:
    lo = np.array([[0.125, -3.5], [1.0, 2.0]])
    hi = lo + 0.375
    result = SearchResult(
        family="f",
        initial_box=Box((-4.0, -4.0), (4.0, 4.0)),
        n_measurements=1,
        outliers_tolerated=0,
        leaves_lo=lo,
        leaves_hi=hi,
        leaf_outliers=np.zeros(2, dtype=np.int64),
        leaf_kinds=np.zeros(2, dtype=np.int8),
        clusters=[Cluster(tuple(lo[0]), tuple(hi[0]), 1, 0, (0,))],
        stop_reason="exhausted",
        stats=SearchStats(),
        settings={},
        elapsed=0.0,
    )
    o = OFFSETS["ecef"]
    moved = result.translated(o)
    want_lo, want_hi = shift_outward(lo, hi, o)
    assert np.array_equal(moved.leaves_lo, want_lo) and np.array_equal(moved.leaves_hi, want_hi)
    box_lo, box_hi = shift_outward(result.initial_box.lo, result.initial_box.hi, o)
    assert moved.initial_box == Box.from_bounds(box_lo, box_hi)
