"""The default box does not depend on the unit of the data (its margin is relative)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import sosbox
from sosbox_range.models.bounds import default_box
from sosbox_range.models.families import family_parameters

TRUTH = np.array([3.0, 4.0])
ROBOTS = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0], [5.0, -3.0]])
ERROR = 0.01


def _data(scale: float) -> tuple[np.ndarray, np.ndarray, float]:
    noise = np.array([0.004, -0.007, 0.002, -0.001, 0.006])
    ranges = np.linalg.norm(ROBOTS - TRUTH, axis=1) + noise
    return ROBOTS * scale, ranges * scale, ERROR * scale


@pytest.mark.parametrize("scale", [1e-9, 1e-6, 1e-3, 1e3, 1e6])
def test_the_box_scales_with_the_data(scale: float) -> None:
    lo1, hi1 = default_box(*_data(1.0)[:2], 0, ERROR)
    pos, ranges, error = _data(scale)
    lo, hi = default_box(pos, ranges, 0, error)
    width = float(np.max(hi - lo))
    np.testing.assert_allclose(lo, lo1 * scale, rtol=0, atol=1e-9 * width)
    np.testing.assert_allclose(hi, hi1 * scale, rtol=0, atol=1e-9 * width)
    assert np.all(lo <= TRUTH * scale) and np.all(TRUTH * scale <= hi)


@pytest.mark.parametrize("scale", [1e-12, 1e-9, 1e-6])
def test_small_units_search_like_metres(scale: float) -> None:
    """Same levels and the truth kept, whatever the unit (min_size is an area)."""
    levels = {}
    for s in (1.0, scale):
        pos, ranges, error = _data(s)
        box = default_box(pos, ranges, 0, error)
        theta = family_parameters(pos, ranges, error)
        result = sosbox.search("range2d-bounded", theta, box, min_size=1e-4 * s * s)
        assert result.complete and result.contains(TRUTH * s, 0.0)
        levels[s] = result.stats.levels
    assert abs(levels[scale] - levels[1.0]) <= 1, levels


@pytest.mark.parametrize("seed", range(30))
def test_rounding_never_cuts_the_exact_bounds(seed: int) -> None:
    """The box holds the exact q-relaxed bounds (rational arithmetic), far from the origin too."""
    rng = np.random.default_rng(seed)
    offset = rng.choice([0.0, 1e7, -3e9]) * rng.uniform(0.5, 1.0, 2)
    scale = 10.0 ** rng.uniform(-9, 3)
    pos = offset + rng.uniform(-1, 1, (6, 2)) * scale
    truth = offset + rng.uniform(-0.2, 0.2, 2) * scale
    ranges = np.linalg.norm(pos - truth, axis=1) * (1 + rng.uniform(-1e-12, 1e-12, 6))
    error = float(rng.choice([0.0, 1e-15, 1e-3])) * scale
    b = int(rng.integers(0, 3))
    lo, hi = default_box(pos, ranges, b, error)
    for j in range(2):
        p = [Fraction(v) for v in pos[:, j]]
        R = [Fraction(r) + Fraction(error) for r in ranges]
        up = sorted(pk + rk for pk, rk in zip(p, R, strict=True))
        down = sorted(pk - rk for pk, rk in zip(p, R, strict=True))
        exact_lo, exact_hi = sorted([down[-1 - b], up[b]])
        assert Fraction(lo[j]) <= exact_lo and exact_hi <= Fraction(hi[j])
