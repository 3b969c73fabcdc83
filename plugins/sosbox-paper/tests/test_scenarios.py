"""The scenario generators: documented sizes, determinism, CSV round trip, outliers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sosbox_paper.outliers import inject_outliers
from sosbox_paper.scenarios import (
    NOISE_LEVELS,
    Scenario,
    make_scenario,
    plaza1_noise_std,
    scenario3,
    scenario4,
)
from sosbox_range.io.measurements import load_measurements, load_truth

SIZES = {
    "scenario1": (3, 15),
    "scenario2": (4, 160),
    "scenario3": (6, 6654),
    "scenario4": (4, 3529),
}
CONFIGS = [(name, noise) for name, levels in NOISE_LEVELS.items() for noise in levels]


def _same(a: Scenario, b: Scenario) -> None:
    np.testing.assert_array_equal(a.beacon_id, b.beacon_id)
    np.testing.assert_array_equal(a.robot, b.robot)
    np.testing.assert_array_equal(a.range, b.range)
    np.testing.assert_array_equal(a.true_range, b.true_range)
    np.testing.assert_array_equal(a.outlier, b.outlier)
    assert a.truth == b.truth


@pytest.mark.parametrize(("name", "noise"), CONFIGS)
def test_sizes_and_determinism(name: str, noise: str) -> None:
    scn = make_scenario(name, noise)
    n_beacons, n_ranges = SIZES[name]
    assert scn.name == name and scn.noise == noise and scn.dim == 2
    assert len(scn.truth) == n_beacons and scn.n_measurements == n_ranges
    assert set(scn.beacon_id.tolist()) == set(scn.ids)
    assert np.all(scn.range >= 0)
    assert not scn.outlier.any()
    _same(scn, make_scenario(name, noise))
    assert scn.search_box is not None
    lo, hi = np.asarray(scn.search_box[0]), np.asarray(scn.search_box[1])
    for x in scn.truth.values():
        assert np.all(lo < x) and np.all(np.asarray(x) < hi)
    # true_range is the distance to the true beacon (Plaza1: up to float rounding)
    truth = np.asarray([scn.truth[b] for b in scn.beacon_id.tolist()])
    np.testing.assert_allclose(
        np.linalg.norm(scn.robot - truth, axis=1), scn.true_range, rtol=1e-9, atol=1e-6
    )


@pytest.mark.parametrize("name", ["scenario1", "scenario2", "scenario3", "scenario4"])
def test_noise_free_ranges_are_exact(name: str) -> None:
    scn = make_scenario(name, "none")
    np.testing.assert_array_equal(scn.range, scn.true_range)


def test_round_robin_counts() -> None:
    assert make_scenario("scenario1").counts() == {"1": 5, "2": 5, "3": 5}
    assert set(make_scenario("scenario2").counts().values()) == {40}
    assert set(scenario3().counts().values()) == {1109}


def test_scenario3_noise1_statistics() -> None:
    err = scenario3("noise1").range - scenario3("none").range
    assert abs(err.mean()) < 0.01
    assert abs(err.std() - 0.1) < 0.005
    assert not np.array_equal(scenario3("noise1", seed=99).range, scenario3("noise1").range)


def test_scenario4_configurations() -> None:
    clean, n1, n2 = scenario4("none"), scenario4("noise1"), scenario4("noise2")
    assert clean.counts() == {"0": 902, "1": 893, "5": 848, "6": 886}
    std = plaza1_noise_std(n2.range, n2.true_range, n2.beacon_id)
    assert set(std) == {"0", "1", "5", "6"}
    assert all(0.9 < s < 1.35 for s in std.values())  # README: 1.00 / 1.29 / 1.27 / 0.98
    for b in clean.ids:
        m = clean.beacon_id == b
        bias = float(np.mean(n2.range[m] - n2.true_range[m]))
        assert 2.5 < bias < 3.0  # README: +2.60 / 2.90 / 2.79 / 2.88
        e1 = n1.range[m] - n1.true_range[m]
        assert abs(e1.mean()) < 0.15
        assert abs(e1.std(ddof=1) - std[b]) < 0.1


def test_csv_round_trip(tmp_path: Path) -> None:
    scn = inject_outliers(make_scenario("scenario2"), 0.25, beacons="3")
    meas = load_measurements(scn.write_csv(tmp_path / "ranges.csv"))
    truth = load_truth(scn.write_truth_csv(tmp_path / "beacons.csv"))
    header = (tmp_path / "ranges.csv").read_text().splitlines()[0]
    assert header == "beacon_id,robot_x,robot_y,range,true_range"
    assert truth == scn.truth
    assert meas.ids == scn.ids and meas.dim == 2
    direct = scn.to_measurements()
    for a, b in zip(meas.beacons, direct.beacons, strict=True):
        assert a.id == b.id
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.ranges, b.ranges)
    scn.write_trajectory_csv(tmp_path / "traj.csv")
    assert (tmp_path / "traj.csv").read_text().splitlines()[0] == "x,y"


def test_inject_outliers() -> None:
    base = scenario4("none")
    ids = base.ids
    small = inject_outliers(base, 0.1, beacons=ids[0], seed=5)
    big = inject_outliers(base, 0.3, beacons=ids[0], seed=5)
    rows = base.beacon_id == ids[0]
    assert small.outlier.sum() == math.floor(0.1 * rows.sum())
    assert big.outlier.sum() == math.floor(0.3 * rows.sum())
    assert not small.outlier[~rows].any()
    np.testing.assert_array_equal(small.range[~rows], base.range[~rows])
    # nested sweep: the 10 % outliers are among the 30 % ones, with the same values
    assert np.all(big.outlier[small.outlier])
    np.testing.assert_array_equal(big.range[small.outlier], small.range[small.outlier])
    gross = np.abs(big.range - base.range)[big.outlier]
    assert gross.min() >= 5.0 and gross.max() <= 30.0
    assert np.all(big.range >= 0)
    np.testing.assert_array_equal(big.true_range, base.true_range)
    _same(big, inject_outliers(base, 0.3, beacons=ids[0], seed=5))
    every = inject_outliers(base, 0.2)
    for b in ids:
        m = base.beacon_id == b
        assert every.outlier[m].sum() == math.floor(0.2 * m.sum() + 1e-9)
    assert every.noise == "none+outliers20"
    assert not inject_outliers(base, 0.0).outlier.any()


def test_bad_names() -> None:
    with pytest.raises(ValueError, match="unknown scenario"):
        make_scenario("scenario9")
    with pytest.raises(ValueError, match="noise configuration"):
        make_scenario("scenario1", "noise1")
    with pytest.raises(ValueError, match="fraction"):
        inject_outliers(make_scenario("scenario1"), 1.5)
    with pytest.raises(KeyError):
        inject_outliers(make_scenario("scenario1"), 0.1, beacons="nope")
