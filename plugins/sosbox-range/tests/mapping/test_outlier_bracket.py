"""The certified outlier bracket [c_lo, c_hi] of ``--outliers auto`` against brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
import synthetic
from numpy.typing import NDArray

from sosbox_range import BeaconData, MapOptions
from sosbox_range.mapping.budget import auto_tolerated, tuned_budget
from sosbox_range.mapping.passes import with_model_resolution
from sosbox_range.mapping.point_count import counts_at
from sosbox_range.models.range_models import BoundedError, ExactRange, RangeModel, ScaledRange

BEACON = np.array([0.7, -1.3])
TRUE_S = 1.05
E = 0.3


def scaled_data(outliers: int, seed: int = 0) -> BeaconData:
    """40 robots on a circle, ranges read with scale ``1 / TRUE_S``, noise within 0.1 m,
    the first ``outliers`` ranges 5 m too long."""
    pos = synthetic.circle(40)
    rng = np.random.default_rng(seed)
    r = (synthetic.ranges(pos, BEACON) + rng.uniform(-0.1, 0.1, 40)) / TRUE_S
    r[:outliers] += 5.0
    return BeaconData("b", pos, r)


def brute_counts(data: BeaconData, model: RangeModel, points: NDArray[np.float64]) -> NDArray:
    """Fewest violated ranges per point by brute force over a fine grid of ``s`` (no sweep)."""
    d = np.linalg.norm(points[:, None, :] - data.positions[None, :, :], axis=2)
    if isinstance(model, ScaledRange):
        s = np.linspace(*model.scale_interval, 801)
        bad = np.abs(s[None, :, None] * data.ranges[None, None, :] - d[:, None, :]) > E
        return np.asarray(bad.sum(axis=2).min(axis=1))
    return np.asarray((np.abs(data.ranges[None, :] - d) > E).sum(axis=1))


def grid(half: float = 1.5, step: float = 0.1) -> NDArray[np.float64]:
    axis = np.arange(-half, half + step / 2, step)
    xs, ys = np.meshgrid(BEACON[0] + axis, BEACON[1] + axis, indexing="ij")
    return np.column_stack([xs.ravel(), ys.ravel()])


def bracket(data: BeaconData, model: RangeModel, k: float = 1.0) -> dict:  # type: ignore[type-arg]
    opts = MapOptions.create(model=model, auto_outliers=k, min_size=0.04, box=((-3, -4), (3, 2)))
    settings = with_model_resolution(opts.settings, model, 2)
    info, _ = tuned_budget(data, opts, settings)
    return info


@pytest.mark.parametrize(
    "model", [ScaledRange(E, scale_resolution=0.01), BoundedError(E)], ids=["scale", "bounded"]
)
@pytest.mark.parametrize("outliers", [0, 3])
def test_c_lo_below_brute_force_and_c_hi_witnessed(model: RangeModel, outliers: int) -> None:
    data = scaled_data(outliers) if isinstance(model, ScaledRange) else _unscaled(outliers)
    info = bracket(data, model)
    fewest = int(brute_counts(data, model, grid()).min())
    assert info["c_lo"] <= fewest
    assert info["c_lo"] <= info["c_hi"]
    assert outliers <= fewest  # the gross outliers cannot be fitted
    # the witness really violates c_hi ranges, by an independent count at its (x, s)
    w = info["witness"]
    d = np.linalg.norm(np.asarray(w["x"]) - data.positions, axis=1)
    s = w["s"] if isinstance(model, ScaledRange) else 1.0
    assert int(np.sum(np.abs(s * data.ranges - d) > E)) == info["c_hi"] == w["count"]
    assert info["tolerated"] == auto_tolerated(info["c_hi"], 1.0)


def _unscaled(outliers: int) -> BeaconData:
    pos = synthetic.circle(40)
    r = synthetic.ranges(pos, BEACON) + np.random.default_rng(1).uniform(-0.1, 0.1, 40)
    r[:outliers] += 5.0
    return BeaconData("b", pos, r)


def test_the_truth_is_within_the_budget() -> None:
    model = ScaledRange(E, scale_resolution=0.01)
    data = scaled_data(3)
    info = bracket(data, model)
    truth_count = int(counts_at(BEACON[None, :], data.positions, data.ranges, model).counts[0])
    assert truth_count == 3  # the data meet the assumptions: only the gross outliers
    assert truth_count <= info["tolerated"]


def test_counts_at_is_the_optimum_over_s() -> None:
    """The sweep's count holds at its own ``s`` and is never above a fine grid of ``s``."""
    model = ScaledRange(E)
    data = scaled_data(3, seed=4)
    points = grid(1.0, 0.25)
    counted = counts_at(points, data.positions, data.ranges, model)
    d = np.linalg.norm(points[:, None, :] - data.positions[None, :, :], axis=2)
    direct = np.sum(np.abs(counted.scales[:, None] * data.ranges[None, :] - d) > E, axis=1)
    assert np.array_equal(direct, counted.counts)
    brute = brute_counts(data, model, points)
    assert np.all(counted.counts <= brute) and np.mean(counted.counts == brute) > 0.9


def test_the_exact_model_keeps_the_certified_rule() -> None:
    pos = synthetic.circle(20)
    r = synthetic.ranges(pos, BEACON)
    r[:2] += 5.0
    info = bracket(BeaconData("b", pos, r), ExactRange(), k=1.5)
    assert info["c_hi"] is None and info["witness"] is None and "exact" in info["how"]
    assert info["tolerated"] == info["c_lo"] + math.ceil(1.5 * math.sqrt(info["c_lo"] + 1))
    assert info["c_lo"] <= 2
