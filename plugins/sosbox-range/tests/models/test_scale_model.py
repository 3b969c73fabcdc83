"""The scale model: ``|s r - |x - p|| <= e`` with the scale ``s`` an unknown of the search."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import synthetic
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from sosbox.errors import ConfigError
from sosbox.plugin_api import get_registry
from sosbox_range import BeaconData, MapOptions, map_beacon
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.mapping.search import search_beacon
from sosbox_range.models.families import FAMILY_NAMES, build_family
from sosbox_range.models.range_models import ScaledRange
from sosbox_range.output.document import beacon_to_dict

FloatArray = NDArray[np.float64]
SCALE = 0.934  # Plaza1: the radios read about 7 % long, d = s r


def scaled_ranges(
    pos: FloatArray, beacon: FloatArray, scale: float, e: float, rng: np.random.Generator
) -> FloatArray:
    """Ranges with ``s r - d`` uniform in ``[-0.99 e, 0.99 e]``, clipped at 0 (in the band)."""
    d = synthetic.ranges(pos, beacon)
    return np.maximum((d + rng.uniform(-0.99 * e, 0.99 * e, d.shape)) / scale, 0.0)


def with_outliers(r: FloatArray, count: int, rng: np.random.Generator) -> FloatArray:
    """``r`` with ``count`` random entries replaced by gross outliers (0 to 40 m)."""
    out = r.copy()
    out[rng.choice(len(r), count, replace=False)] = rng.uniform(0.0, 40.0, count)
    return out


def near_pass(beacon: FloatArray, e: float, n: int) -> FloatArray:
    """``n`` robot positions on a straight pass within ``e / 2`` of the beacon."""
    offsets = np.zeros((n, len(beacon)))
    offsets[:, 0] = np.linspace(-e / 2, e / 2, n)
    return np.asarray(beacon + offsets)


@dataclass(frozen=True)
class NaiveScaledRange(ScaledRange):
    """The unsound form: ``|x - p|^2 - (s r - e)^2 >= 0`` for every measurement."""

    def lower_valid(self, ranges: FloatArray) -> NDArray[np.bool_]:
        return np.ones(np.shape(ranges), dtype=bool)


def options(model: ScaledRange, min_size: float, **settings_: object) -> MapOptions:
    return MapOptions.create(model=model, min_size=min_size, outlier_fraction=0.15, **settings_)


def truth_kept(res: BeaconResult, beacon: FloatArray, scale: float) -> bool:
    assert res.search is not None
    return res.search.contains((*beacon, scale))


def test_the_families_are_registered_and_separable() -> None:
    reg = get_registry()
    for dim in (2, 3):
        name = ScaledRange.family_for(dim)
        assert name in FAMILY_NAMES and name == f"range{dim}d-scale"
        assert "sosbox-range" in reg.families.origins[name]
        template = build_family(name)
        assert template is ScaledRange.template(dim) and template.separable
        assert template.exact_available
        assert [c.kind for c in template.constraints] == ["ge", "ge"]


@pytest.mark.parametrize("e", [0.0, 1.0])
def test_the_constraints_are_the_band(e: float) -> None:
    model = ScaledRange(e)
    rng = np.random.default_rng(3)
    pos, x, s = rng.uniform(-10, 10, (8, 2)), np.array([1.5, -2.0]), 0.9
    r = np.abs(rng.uniform(0, 20, 8))
    theta = model.parameters(pos, r)
    upper, lower = (c.gram(theta) for c in model.template(2).constraints)
    u = np.array([*x, s, 1.0])
    d2 = np.sum((x - pos) ** 2, axis=1)
    valid = r * 0.8 >= e
    np.testing.assert_allclose(np.einsum("i,kij,j->k", u, upper, u), (s * r + e) ** 2 - d2)
    expected = d2 - np.where(valid, s * r - e, 0.0) ** 2
    np.testing.assert_allclose(np.einsum("i,kij,j->k", u, lower, u), expected, atol=1e-9)


def test_the_model_validates_its_arguments() -> None:
    assert ScaledRange(1).error_bound == 1.0 and ScaledRange(0.5).scale_interval == (0.8, 1.2)
    for bad in [(-1.0, (0.8, 1.2)), (1.0, (0.0, 1.2)), (1.0, (1.2, 0.8)), (1.0, (0.9,))]:
        with pytest.raises(ConfigError):
            ScaledRange(bad[0], bad[1])  # type: ignore[arg-type]
    opts = MapOptions(model=ScaledRange(2.0, (0.9, 1.1)))
    assert opts.to_dict()["error_bound"] == 2.0 and opts.to_dict()["scale"] == [0.9, 1.1]


def test_lower_constraint_is_kept_only_where_r_s_min_is_at_least_e() -> None:
    model = ScaledRange(1.0, (0.8, 1.2))
    r = np.array([0.0, 1.0, 1.25, 1.3, 5.0])  # 1.25 * 0.8 = 1.0 exactly: kept only if proven
    np.testing.assert_array_equal(model.lower_valid(r), [False, False, False, True, True])
    theta = model.parameters(np.zeros((5, 2)), r)
    np.testing.assert_array_equal(theta[:, -2], [0, 0, 0, 1.3, 5.0])
    np.testing.assert_array_equal(theta[:, -1], [0, 0, 0, 1.0, 1.0])


def test_default_box_uses_the_largest_scale_and_the_scale_interval() -> None:
    pos = synthetic.circle(24)
    r = synthetic.ranges(pos, np.array([1.0, 2.0]))
    model = ScaledRange(0.5, (0.9, 1.1))
    assert np.all(model.reach(r) >= r * 1.1 + 0.5)
    lo, hi = model.default_box(pos, r, 2)
    assert lo.shape == (3,) and (lo[2], hi[2]) == (0.9, 1.1)
    corners = ((*lo,), (*hi,))
    position, extras = model.split(corners)
    assert len(position[0]) == 2 and extras == {"s": (0.9, 1.1)}
    assert model.axes(2, 6) == (0, 1, None, None, None, None)


def test_naive_lower_constraint_prunes_the_true_beacon_when_the_robot_passes_close() -> None:
    """A robot within ``e`` of the beacon: ``s r - e < 0``, and ``(s r - e)^2 > |x - p|^2``."""
    e, beacon = 1.0, np.array([2.0, -1.0])
    rng = np.random.default_rng(7)
    pos = np.vstack([synthetic.circle(30), near_pass(beacon, e, 9)])
    r = scaled_ranges(pos, beacon, SCALE, e, rng)
    d = synthetic.ranges(pos, beacon)
    near = d < e / 2
    assert np.all(np.abs(SCALE * r - d) <= e)  # the band holds at the truth
    assert np.all(d[near] ** 2 - (SCALE * r[near] - e) ** 2 < 0)  # the naive constraint does not
    beacon_data = BeaconData("b", pos, r)
    naive = search_beacon(beacon_data, options(NaiveScaledRange(e), 1e-2), truth=beacon)
    sound = search_beacon(beacon_data, options(ScaledRange(e), 1e-2), truth=beacon)
    assert naive.outliers_tolerated < np.sum(near)
    assert not truth_kept(naive, beacon, SCALE)
    assert truth_kept(sound, beacon, SCALE) and sound.contains_truth


@pytest.mark.parametrize(
    ("dim", "beacon", "min_size"),
    [(2, np.array([2.7, -1.9]), 1e-4), (3, np.array([2.7, -1.9, 1.2]), 1e-3)],
)
def test_scale_error_and_outliers_keep_the_truth(
    dim: int, beacon: FloatArray, min_size: float
) -> None:
    e = 0.5
    rng = np.random.default_rng(dim)
    pos = synthetic.lawnmower(60, dim=dim)
    r = with_outliers(scaled_ranges(pos, beacon, SCALE, e, rng), 6, rng)
    res = map_beacon(BeaconData("b", pos, r), options(ScaledRange(e), min_size), truth=beacon)
    assert isinstance(res, BeaconResult)
    assert res.family == f"range{dim}d-scale" and res.status == "ok"
    assert res.search is not None and res.search.backend_info["chosen"] == "separable"
    assert res.initial_box is not None and len(res.initial_box[0]) == dim
    assert truth_kept(res, beacon, SCALE) and res.contains_truth
    lo, hi = res.extras["s"]
    assert lo <= SCALE <= hi and hi - lo < 0.2
    assert beacon_to_dict(res)["extras"] == {"s": [lo, hi]}


def test_a_3d_straight_line_still_leaves_a_ring_reported_as_ambiguous() -> None:
    """The fill of the best cluster is measured on its position projection.

    In ``(x, s)`` the consistent set of the 3D tests above is a thin ridge that
    fills little of its 4D hull; projected, a solid box (``ok``), a ring here.
    """
    pos = np.column_stack([np.linspace(-10.0, 10.0, 10), np.zeros(10), np.zeros(10)])
    beacon = np.array([1.3, 4.2, 2.5])
    data = BeaconData("line", pos, synthetic.ranges(pos, beacon) / SCALE)
    res = search_beacon(data, options(ScaledRange(0.0), 1e-4))
    assert res.status == "ambiguous" and "fill" in res.message, res.message
    radius = float(np.hypot(beacon[1], beacon[2]))
    for angle in np.linspace(0.0, 2 * np.pi, 5):
        mirror = np.array([beacon[0], radius * np.cos(angle), radius * np.sin(angle)])
        assert res.search is not None and res.search.contains((*mirror, SCALE), 1e-9)


def test_exact_verification_agrees() -> None:
    e, beacon = 0.5, np.array([1.0, 2.0])
    rng = np.random.default_rng(11)
    pos = np.vstack([synthetic.circle(10), near_pass(beacon, e, 2)])
    r = with_outliers(scaled_ranges(pos, beacon, SCALE, e, rng), 1, rng)
    data = BeaconData("b", pos, r)
    margin = search_beacon(data, options(ScaledRange(e), 1e-2))
    exact = search_beacon(data, options(ScaledRange(e), 1e-2, verify="exact"))
    assert margin.search is not None and exact.search is not None
    assert exact.box == margin.box and exact.extras == margin.extras
    np.testing.assert_array_equal(exact.search.leaves_lo, margin.search.leaves_lo)
    assert truth_kept(exact, beacon, SCALE)


@settings(max_examples=12, deadline=None)
@given(
    dim=st.sampled_from([2, 3]),
    seed=st.integers(0, 10_000),
    scale=st.floats(0.82, 1.18),
    e=st.sampled_from([0.3, 1.0]),
    n_near=st.integers(1, 8),
    n_outliers=st.integers(0, 4),
)
def test_the_truth_is_never_pruned(
    dim: int, seed: int, scale: float, e: float, n_near: int, n_outliers: int
) -> None:
    rng = np.random.default_rng(seed)
    beacon = rng.uniform(-5, 5, dim)
    pos = np.vstack([synthetic.circle(26, dim=dim), near_pass(beacon, e, n_near)])
    r = with_outliers(scaled_ranges(pos, beacon, scale, e, rng), n_outliers, rng)
    opts = options(ScaledRange(e), 1e-2 if dim == 2 else 1e-1)
    res = search_beacon(BeaconData("b", pos, r), opts)
    assert res.outliers_tolerated >= n_outliers
    assert truth_kept(res, beacon, scale)
