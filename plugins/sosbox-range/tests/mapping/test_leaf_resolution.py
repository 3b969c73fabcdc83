"""The resolution chosen from the band and the scene."""

from __future__ import annotations

import numpy as np
import pytest

from sosbox.plugin_api import ConfigError
from sosbox_range.mapping.leaf_resolution import (
    MAX_LEAVES,
    MAX_SCALE_STEPS,
    MIN_SCALE_STEPS,
    choose_resolution,
)

BOX2 = ((-50.0, -50.0), (50.0, 50.0))


def test_leaf_is_a_tenth_of_the_band() -> None:
    res = choose_resolution(1.0, np.array([10.0, 80.0]), BOX2, (0.8, 1.2))
    assert res.min_size == pytest.approx(0.01)
    assert res.leaf_width == pytest.approx(0.1)
    assert res.scale_resolution == pytest.approx(0.1 / 80.0)
    assert "E/10" in res.how


def test_3d_leaf_is_a_cube() -> None:
    box = ((0.0, 0.0, 0.0), (2.0, 2.0, 2.0))
    res = choose_resolution(0.5, np.array([5.0]), box)
    assert res.min_size == pytest.approx(0.05**3)
    assert res.scale_resolution is None


def test_a_tiny_band_is_bounded_by_the_leaf_count() -> None:
    res = choose_resolution(1e-5, np.array([20.0]), BOX2, (0.8, 1.2))
    assert res.min_size == pytest.approx(100.0 * 100.0 / MAX_LEAVES)
    assert res.scale_resolution == pytest.approx(0.4 / MAX_SCALE_STEPS)
    assert "leaves" in res.how


def test_a_wide_band_still_splits_the_scale() -> None:
    res = choose_resolution(5.0, np.array([2.0]), BOX2, (0.8, 1.2))
    assert res.scale_resolution == pytest.approx(0.4 / MIN_SCALE_STEPS)


@pytest.mark.parametrize("e", [0.0, -1.0, float("nan"), float("inf")])
def test_a_band_must_be_positive(e: float) -> None:
    with pytest.raises(ConfigError):
        choose_resolution(e, np.array([1.0]), BOX2)
