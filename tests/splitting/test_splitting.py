"""Split strategies: children cover their parent exactly (1-4D), and have the documented shape."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from core_helpers import assert_children_cover, random_boxes

from sosbox.plugins.manager import Registry
from sosbox.splitting import BUILTIN_STRATEGIES

EXPECTED_CHILDREN: dict[str, Callable[[int], int]] = {
    "quad": lambda n: 2**n,
    "bisect-longest": lambda n: 2,
    "offset": lambda n: 3**n,
}


def test_builtins_are_registered(registry: Registry) -> None:
    assert {s.name for s in BUILTIN_STRATEGIES} == set(EXPECTED_CHILDREN)
    for name in EXPECTED_CHILDREN:
        assert registry.splits.get(name).name == name
        assert registry.splits.origins[name] == "sosbox (built-in)"


@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("name", list(EXPECTED_CHILDREN))
def test_children_cover_the_parent(name: str, n: int, registry: Registry) -> None:
    strategy = registry.splits.get(name)
    rng = np.random.default_rng(100 * n + len(name))
    lo, hi = random_boxes(rng, 25, n)
    child_lo, child_hi = strategy.split(lo, hi)
    assert child_lo.shape == (25, EXPECTED_CHILDREN[name](n), n)
    assert_children_cover(lo, hi, child_lo, child_hi)
    # Random points of each parent (and its corners) lie in some child.
    for m in range(25):
        pts = lo[m] + (hi[m] - lo[m]) * rng.uniform(0.0, 1.0, (200, n))
        corners = np.array(np.meshgrid(*zip(lo[m], hi[m], strict=True))).reshape(n, -1).T
        pts = np.vstack([pts, corners])
        inside = np.all(
            (child_lo[m][None] <= pts[:, None]) & (pts[:, None] <= child_hi[m][None]), axis=-1
        )
        assert inside.any(axis=1).all()


def test_quad_children_are_equal_halves(registry: Registry) -> None:
    lo, hi = np.array([[0.0, -2.0, 1.0]]), np.array([[4.0, 2.0, 1.5]])
    child_lo, child_hi = registry.splits.get("quad").split(lo, hi)
    widths = child_hi[0] - child_lo[0]
    assert np.allclose(widths, (hi - lo) / 2)
    corners = {tuple(row) for row in child_lo[0]}
    assert corners == {(a, b, c) for a in (0.0, 2.0) for b in (-2.0, 0.0) for c in (1.0, 1.25)}


def test_bisect_longest_halves_the_longest_side(registry: Registry) -> None:
    lo = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    hi = np.array([[1.0, 3.0, 2.0], [2.0, 2.0, 1.0]])  # second: tie -> lowest axis
    child_lo, child_hi = registry.splits.get("bisect-longest").split(lo, hi)
    assert np.array_equal(child_hi[0, 0], [1.0, 1.5, 2.0])
    assert np.array_equal(child_lo[0, 1], [0.0, 1.5, 0.0])
    assert np.array_equal(child_hi[1, 0], [1.0, 2.0, 1.0])
    assert np.array_equal(child_lo[1, 1], [1.0, 0.0, 0.0])


@pytest.mark.parametrize("n", [1, 2, 3])
def test_offset_puts_quad_cut_lines_inside_a_child(n: int, registry: Registry) -> None:
    """A point on a midpoint cut (the centre, say) is strictly inside an offset child."""
    rng = np.random.default_rng(n)
    lo, hi = random_boxes(rng, 10, n)
    centre = (lo + hi) / 2
    child_lo, child_hi = registry.splits.get("offset").split(lo, hi)
    strictly = np.all((child_lo < centre[:, None]) & (centre[:, None] < child_hi), axis=-1)
    assert np.all(strictly.sum(axis=1) == 1)
    rel = (child_lo[0] - lo[0]) / (hi[0] - lo[0])
    assert set(np.round(rel.ravel(), 12)) == {0.0, 0.25, 0.75}


def test_coverage_check_catches_gaps_and_overlaps() -> None:
    """The checker above is not vacuous: a rounding gap or an overlap is reported."""
    lo, hi = np.array([[0.0, 0.0]]), np.array([[1.0, 1.0]])
    good_lo = np.array([[[0.0, 0.0], [0.5, 0.0]]])
    good_hi = np.array([[[0.5, 1.0], [1.0, 1.0]]])
    assert_children_cover(lo, hi, good_lo, good_hi)
    gap_lo = good_lo.copy()
    gap_lo[0, 1, 0] = np.nextafter(0.5, 1.0)
    with pytest.raises(AssertionError, match="gap"):
        assert_children_cover(lo, hi, gap_lo, good_hi)
    twice_lo = np.concatenate([good_lo, good_lo[:, :1]], axis=1)
    twice_hi = np.concatenate([good_hi, good_hi[:, :1]], axis=1)
    with pytest.raises(AssertionError, match="overlap"):
        assert_children_cover(lo, hi, twice_lo, twice_hi)
