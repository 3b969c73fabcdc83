"""The baselines recover beacons from exact ranges and behave as documented with outliers."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from sosbox_range.estimators.baselines import (
    BASELINES,
    circle_intersections,
    levenberg_marquardt,
    occupancy_grid,
    robust_least_squares,
    sphere_intersections,
    trilaterate,
)

FloatArray = NDArray[np.float64]


def _data(dim: int, n: int = 120, seed: int = 0) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Robot positions in a 40 m cube/square, a beacon inside, exact ranges."""
    rng = np.random.default_rng(seed)
    beacon = rng.uniform(-10.0, 10.0, dim)
    pos = rng.uniform(-20.0, 20.0, (n, dim))
    return pos, np.linalg.norm(pos - beacon, axis=1), beacon


def _outliers(r: FloatArray, fraction: float, seed: int = 1) -> FloatArray:
    """``r`` with ``fraction`` of its entries increased by 5-30 m."""
    rng = np.random.default_rng(seed)
    out = r.copy()
    hit = rng.permutation(r.shape[0])[: round(fraction * r.shape[0])]
    out[hit] += rng.uniform(5.0, 30.0, hit.shape[0])
    return out


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trilat_and_lm_exact(dim: int, seed: int) -> None:
    pos, r, beacon = _data(dim, seed=seed)
    tri = trilaterate(pos, r)
    assert tri.method == "trilat" and tri.box is None
    assert tri.info["rank"] == dim
    assert tri.error(beacon) < 1e-6
    lm = levenberg_marquardt(pos, r)
    assert lm.error(beacon) < 1e-6
    assert lm.info["success"]
    # LM from a poor start still converges on exact data
    far = levenberg_marquardt(pos, r, x0=beacon + 3.0)
    assert far.error(beacon) < 1e-6


def test_trilat_minimal_measurements() -> None:
    beacon = np.array([1.5, -2.0])
    pos = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    r = np.linalg.norm(pos - beacon, axis=1)
    assert trilaterate(pos, r).error(beacon) < 1e-9


def test_trilat_far_from_origin_is_well_conditioned() -> None:
    pos, r, beacon = _data(2)
    shift = np.array([1e5, -3e5])
    assert trilaterate(pos + shift, r).error(beacon + shift) < 1e-6


def test_trilat_collinear_is_rank_deficient() -> None:
    pos = np.column_stack([np.linspace(0, 10, 20), np.zeros(20)])
    r = np.linalg.norm(pos - [4.0, 3.0], axis=1)
    est = trilaterate(pos, r)
    assert est.info["rank"] == 1
    assert abs(est.estimate[0] - 4.0) < 1e-9  # along the line it is still right


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("cell", [0.25, 0.5])
def test_occgrid_within_one_cell(dim: int, cell: float) -> None:
    pos, r, beacon = _data(dim, n=60)
    est = occupancy_grid(pos, r, cell=cell)
    assert est.method == "occgrid" and est.box is not None
    lo, hi = est.box
    np.testing.assert_allclose(hi - lo, cell)
    assert np.all(lo <= beacon) and np.all(beacon <= hi)  # the winning cell holds it
    assert est.error(beacon) <= cell * np.sqrt(dim) / 2 + 1e-12


def test_occgrid_deterministic_and_capped() -> None:
    pos, r, _ = _data(2, n=400)
    a = occupancy_grid(pos, r, max_pairs=3000, seed=7)
    b = occupancy_grid(pos, r, max_pairs=3000, seed=7)
    np.testing.assert_array_equal(a.estimate, b.estimate)
    assert a.info == b.info
    assert a.info["voters"] <= 3000


def test_occgrid_resists_outliers() -> None:
    pos, r, beacon = _data(2, n=200)
    est = occupancy_grid(pos, _outliers(r, 0.3), cell=0.5)
    assert est.error(beacon) <= 0.5


def test_occgrid_no_votes() -> None:
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    with pytest.raises(ValueError, match="no pair"):
        occupancy_grid(pos, np.array([0.1, 0.1, 0.1]))


def test_circle_intersections_formula() -> None:
    pts = circle_intersections(
        np.array([[0.0, 0.0]]), np.array([5.0]), np.array([[8.0, 0.0]]), np.array([5.0])
    )
    np.testing.assert_allclose(sorted(pts.tolist()), [[4.0, -3.0], [4.0, 3.0]])


def test_sphere_intersections_formula() -> None:
    x = np.array([1.0, 2.0, 3.0])
    centres = [
        np.array([[0.0, 0.0, 0.0]]),
        np.array([[6.0, 0.0, 0.0]]),
        np.array([[0.0, 5.0, 0.0]]),
    ]
    radii = [np.linalg.norm(c - x, axis=1) for c in centres]
    pts = sphere_intersections(*(v for pair in zip(centres, radii, strict=True) for v in pair))
    np.testing.assert_allclose(sorted(pts.tolist()), [[1.0, 2.0, -3.0], [1.0, 2.0, 3.0]])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("loss", ["soft_l1", "huber"])
def test_robust_lm_resists_20_percent_outliers(dim: int, loss: str) -> None:
    pos, r, beacon = _data(dim, n=200, seed=3)
    bad = _outliers(r, 0.2, seed=4)
    start = beacon + 0.8  # e.g. the centre of a sosbox box
    robust = robust_least_squares(pos, bad, start, loss=loss)  # type: ignore[arg-type]
    plain = levenberg_marquardt(pos, bad)
    assert robust.method == "robust-lm"
    assert robust.error(beacon) < 0.25
    assert plain.error(beacon) > 4 * robust.error(beacon)
    assert trilaterate(pos, bad).error(beacon) > 4 * robust.error(beacon)


def test_robust_lm_exact_without_outliers() -> None:
    pos, r, beacon = _data(2)
    assert robust_least_squares(pos, r, beacon + 1.0).error(beacon) < 1e-6


def test_registry_and_input_checks() -> None:
    assert set(BASELINES) == {"trilat", "lm", "occgrid", "robust-lm"}
    pos, r, _ = _data(2)
    with pytest.raises(ValueError, match="shape"):
        trilaterate(pos, r[:-1])
    with pytest.raises(ValueError, match="shape"):
        trilaterate(pos[:, :1], r)
    with pytest.raises(ValueError, match="finite"):
        trilaterate(pos, np.where(np.arange(r.size) == 0, np.nan, r))
    with pytest.raises(ValueError, match="x0"):
        robust_least_squares(pos, r, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="cell"):
        occupancy_grid(pos, r, cell=0.0)
