"""The Python API on synthetic data with known beacons."""

from __future__ import annotations

import numpy as np
import pytest
import synthetic

from sosbox.errors import ConfigError, DataError
from sosbox_range import BeaconData, MapOptions, Measurements, map_beacon, map_beacons
from sosbox_range.mapping.results import summary

RNG = np.random.default_rng(20240601)
TRAJECTORIES_2D = {"circle": synthetic.circle(), "lawnmower": synthetic.lawnmower()}
TRAJECTORIES_3D = {"circle": synthetic.circle(dim=3), "lawnmower": synthetic.lawnmower(dim=3)}
BEACONS_2D = RNG.uniform(-12, 12, (4, 2))
BEACONS_3D = RNG.uniform(-8, 8, (4, 3)) * np.array([1.0, 1.0, 0.5])


def measurements(pos: np.ndarray, beacons: np.ndarray) -> Measurements:
    return Measurements(
        "synthetic",
        pos.shape[1],
        tuple(BeaconData(str(k), pos, synthetic.ranges(pos, b)) for k, b in enumerate(beacons)),
    )


@pytest.mark.parametrize(
    ("trajectories", "beacons", "min_size"),
    [(TRAJECTORIES_2D, BEACONS_2D, 0.01), (TRAJECTORIES_3D, BEACONS_3D, 0.001)],
    ids=["2d", "3d"],
)
def test_noise_free_boxes_contain_the_truth_and_are_small(
    trajectories: dict[str, np.ndarray], beacons: np.ndarray, min_size: float
) -> None:
    dim = beacons.shape[1]
    for pos in trajectories.values():
        truth = {str(k): b for k, b in enumerate(beacons)}
        result = map_beacons(measurements(pos, beacons), truth=truth, min_size=min_size)
        for b in result.beacons:
            assert b.status == "ok", b.message
            assert b.contains_truth, (b.id, b.box, b.truth)
            assert b.error is not None and b.error <= np.sqrt(dim) * 2 * min_size ** (1 / dim)
            # The bound; leaves around a shared corner are split further.
            assert b.size is not None and b.size <= 2 * min_size, (b.id, b.size)


def test_straight_line_shows_the_mirror_ambiguity_as_two_clusters() -> None:
    pos = synthetic.line()
    for beacon in ([2.37, 4.61], [-5.83, 7.29]):
        b = np.asarray(beacon)
        res = map_beacon(BeaconData("m", pos, synthetic.ranges(pos, b)), truth=b)
        assert res.status == "ambiguous"
        assert len(res.clusters) == 2
        mirror = b * [1.0, -1.0]
        for point in (b, mirror):  # the truth and its mirror image each lie in one cluster
            hits = [c for c in res.clusters if np.all((point >= c.lo) & (point <= c.hi))]
            assert len(hits) == 1
        assert res.truth_cluster is not None
        for c in res.clusters:
            assert c.size <= 2 * 0.01 * 2


@pytest.mark.parametrize("offset", [(6.0e5, 9.9e6), (-3.7e6, 4.1e6)], ids=["utm", "ecef-like"])
def test_far_from_the_origin_the_box_is_as_small_as_near_it(offset: tuple[float, float]) -> None:
    """Searching in local coordinates keeps certificates verifiable at UTM-sized coordinates."""
    pos = synthetic.lawnmower(40)
    truth = np.array([3.31, -2.47])
    box = ((-20.0, -20.0), (20.0, 20.0))
    near = map_beacon(
        BeaconData("near", pos, synthetic.ranges(pos, truth)),
        MapOptions.create(box=box),
        truth=truth,
    )
    o = np.asarray(offset)
    far_pos, far_truth = pos + o, truth + o
    far = map_beacon(
        BeaconData("far", far_pos, synthetic.ranges(far_pos, far_truth)),
        MapOptions.create(box=(tuple(box[0] + o), tuple(box[1] + o))),
        truth=far_truth,
    )
    assert far.contains_truth and near.contains_truth
    assert far.size is not None and near.size is not None
    assert far.size <= 2 * 0.01 and far.size <= 2 * near.size
    assert far.stats["certificates_rejected"] == 0


def gross_outliers(fraction: float) -> tuple[BeaconData, np.ndarray]:
    rng = np.random.default_rng(7)
    pos = synthetic.lawnmower(50)
    truth = np.array([4.19, -3.37])
    r = synthetic.ranges(pos, truth)
    bad = rng.choice(r.size, int(fraction * r.size), replace=False)
    r[bad] = rng.uniform(20.0, 40.0, bad.size)  # gross errors, all far too long
    return BeaconData("out", pos, r), truth


def test_tolerated_outliers_keep_the_truth_in_the_box() -> None:
    beacon, truth = gross_outliers(0.2)
    res = map_beacon(beacon, MapOptions.create(outlier_fraction=0.2), truth=truth)
    assert res.outliers_tolerated == int(0.2 * len(beacon))
    assert res.contains_truth and res.status == "ok"
    assert res.outliers == int(0.2 * len(beacon))  # exactly the injected ones are certified
    assert res.size is not None and res.size <= 4 * 0.01


def test_untolerated_outliers_are_reported_not_crashed() -> None:
    beacon, truth = gross_outliers(0.2)
    res = map_beacon(beacon, MapOptions.create(outlier_fraction=0.0), truth=truth)
    assert not res.contains_truth
    assert res.status in ("empty", "dead_end", "ambiguous", "ok")
    if res.box is None:
        assert res.status == "empty" and "consistent" in res.message and res.size is None
    assert res.leaves == sum(res.leaf_kinds.values())


def test_bounded_error_contains_truth_with_noise() -> None:
    rng = np.random.default_rng(3)
    pos = synthetic.circle(60)
    truth = np.array([-2.71, 5.09])
    r = synthetic.ranges(pos, truth) + rng.uniform(-0.3, 0.3, 60)
    res = map_beacon(BeaconData("n", pos, r), MapOptions.create(error_bound=0.3), truth=truth)
    assert res.family == "range2d-bounded" and res.contains_truth
    with_zero = map_beacon(BeaconData("n", pos, r), truth=truth)
    assert with_zero.family == "range2d"


def test_jobs_give_identical_results() -> None:
    data = measurements(synthetic.lawnmower(), BEACONS_2D)
    one = map_beacons(data, outlier_fraction=0.05)
    two = map_beacons(data, outlier_fraction=0.05, jobs=2)
    assert [b.id for b in one.beacons] == [b.id for b in two.beacons]
    for a, b in zip(one.beacons, two.beacons, strict=True):
        assert (a.box, a.leaves, a.stats) == (b.box, b.leaves, b.stats)
        assert summary(a).clusters == b.clusters and b.search is None  # workers send summaries
    kept = map_beacons(data, outlier_fraction=0.05, jobs=2, keep_search=True)
    assert [b.clusters for b in kept.beacons] == [b.clusters for b in one.beacons]


def test_select_beacons_and_errors() -> None:
    data = measurements(synthetic.circle(), BEACONS_2D)
    res = map_beacons(data, beacons=["2", "0"])
    assert [b.id for b in res.beacons] == ["2", "0"]
    with pytest.raises(DataError, match="'9' has no measurements"):
        map_beacons(data, beacons=["9"])
    with pytest.raises(ConfigError, match="error_bound"):
        MapOptions(error_bound=-1.0)
    with pytest.raises(ConfigError, match="inverted"):
        MapOptions.create(box=([0.0, 0.0], [-1.0, 1.0]))
    few = Measurements("x", 2, (BeaconData("f", np.zeros((2, 2)), np.ones(2)),))
    with pytest.raises(DataError, match="too few measurements"):
        map_beacons(few)


def test_user_box_is_used() -> None:
    pos = synthetic.circle()
    truth = BEACONS_2D[0]
    res = map_beacon(
        BeaconData("u", pos, synthetic.ranges(pos, truth)),
        MapOptions.create(box=(truth - 1.0, truth + 3.0)),
        truth=truth,
    )
    np.testing.assert_allclose(res.initial_box[0], truth - 1.0)
    assert res.contains_truth


def test_a_3d_straight_line_leaves_a_ring_reported_as_ambiguous() -> None:
    """From positions on a line in 3D, every point of a circle about the line fits."""
    pos = np.column_stack([np.linspace(-10.0, 10.0, 30), np.zeros(30), np.zeros(30)])
    truth = np.array([1.3, 4.2, 2.5])
    res = map_beacon(
        BeaconData("line", pos, synthetic.ranges(pos, truth)),
        MapOptions.create(min_size=0.01),
        truth=truth,
    )
    assert res.status == "ambiguous", (res.status, res.message)
    # The paving still holds the truth and its whole circle of mirror images.
    assert res.search is not None
    for angle in np.linspace(0.0, 2 * np.pi, 7):
        radius = float(np.hypot(truth[1], truth[2]))
        point = [truth[0], radius * np.cos(angle), radius * np.sin(angle)]
        assert res.search.contains(point, 1e-9)
