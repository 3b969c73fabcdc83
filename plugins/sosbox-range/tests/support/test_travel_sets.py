"""The travel data sets: sizes, the stated band and outliers read back from the files, seeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import travel_sets
from travel_sets import SETS, TARGET_SETS, TravelSet, generate, write_set

from sosbox_range import load_measurements, load_timed_trajectory, load_truth


@pytest.fixture(scope="module")
def sets() -> dict[str, TravelSet]:
    return {name: generate(name) for name in SETS}


def _residuals_from_files(ts: TravelSet, tmp: Path) -> dict[str, np.ndarray]:
    """``s r - |x - p|`` per beacon, from the written CSVs through the product's readers."""
    files = write_set(ts, tmp / ts.name)
    data = load_measurements(files.ranges, trajectory=files.trajectory)
    truth = load_truth(files.beacons, data.dim)
    scale = float(ts.assumptions["scale"])  # type: ignore[arg-type]
    return {
        b.id: scale * b.ranges - np.linalg.norm(b.positions - np.asarray(truth[b.id]), axis=1)
        for b in data.beacons
    }


@pytest.mark.parametrize("name", list(SETS))
def test_the_truth_is_in_the_band_of_every_range_but_the_stated_outliers(
    name: str, sets: dict[str, TravelSet], tmp_path: Path
) -> None:
    ts = sets[name]
    a = ts.assumptions
    res = _residuals_from_files(ts, tmp_path)
    assert set(res) == set(ts.truth)
    for b, r in res.items():
        band = a["band"][b]  # type: ignore[index]
        outside = tuple(int(k) for k in np.flatnonzero(np.abs(r) > band))
        assert outside == a["outliers"][b]  # type: ignore[index]
        assert r.size == a["n_ranges"][b]  # type: ignore[index]
        if name.startswith("clean"):
            assert band == 0.0
            assert np.all(r == 0.0)


def test_sizes_and_geometry(sets: dict[str, TravelSet]) -> None:
    out, room, c3, many = sets["outdoor"], sets["indoor"], sets["clean3d"], sets["many40"]
    assert 4 <= len(out.truth) <= 6 and out.dim == 2
    assert np.allclose(np.ptp(out.traj, axis=0), 50.0)
    assert np.median(np.diff(out.t)) == pytest.approx(0.5, abs=0.05)
    assert len(room.truth) == 4 and room.dim == 2
    anchors = np.array(list(room.truth.values()))
    assert np.all(anchors >= -0.05) and np.all(anchors <= 2.45)
    assert np.all(room.traj > 0.0) and np.all(room.traj < 2.4)
    assert c3.dim == 3 and 4 <= len(c3.truth) <= 6
    assert len({round(x[2], 3) for x in c3.truth.values()}) == len(c3.truth)
    centred = c3.traj - c3.traj.mean(axis=0)
    assert np.linalg.svd(centred, compute_uv=False)[-1] > 0.1 * np.sqrt(len(c3.traj))
    assert len(many.truth) == 40
    assert all(12 <= n <= 80 for n in many.assumptions["n_ranges"].values())  # type: ignore[attr-defined]
    for ts in sets.values():
        assert np.all(np.diff(ts.traj_t) > 0)
        assert ts.t.min() > ts.traj_t[0] and ts.t.max() < ts.traj_t[-1]
        assert np.all(ts.ranges >= 0)
        counts = ts.assumptions["n_ranges"].values()  # type: ignore[attr-defined]
        assert sum(counts) == ts.ranges.size


def test_outlier_shares_and_scale_are_as_stated(sets: dict[str, TravelSet]) -> None:
    def share(name: str, b: str) -> float:
        a = sets[name].assumptions
        return len(a["outliers"][b]) / a["n_ranges"][b]  # type: ignore[index]

    assert 0.18 <= share("outliers25", "g1") <= 0.32
    assert 0.18 <= share("outliers25", "g3") <= 0.32
    assert all(share("outliers25", b) <= 0.03 for b in ("g0", "g2", "g4"))
    for name in ("outdoor", "indoor", "many40"):
        total = sum(len(v) for v in sets[name].assumptions["outliers"].values())  # type: ignore[attr-defined]
        assert 0.01 <= total / sets[name].ranges.size <= 0.1
    # the least-squares scale of the inliers recovers the stated one (d = s r)
    ts = sets["outdoor"]
    d, r = [], []
    for b, x in ts.truth.items():
        pos, rb = ts.per_beacon(b)
        keep = np.setdiff1d(np.arange(rb.size), ts.assumptions["outliers"][b])  # type: ignore[index]
        d.append(np.linalg.norm(pos[keep] - np.asarray(x), axis=1))
        r.append(rb[keep])
    dd, rr = np.concatenate(d), np.concatenate(r)
    assert ts.assumptions["scale"] == 1.04
    assert float(dd @ rr / (rr @ rr)) == pytest.approx(1.04, abs=0.005)


def test_centimetres_is_the_indoor_room_in_cm(sets: dict[str, TravelSet]) -> None:
    cm, room = sets["centimetres"], sets["indoor"]
    assert np.allclose(cm.ranges * 0.01, room.ranges, rtol=1e-12, atol=0)
    assert cm.assumptions["units"] == {"trajectory": "m", "ranges": "cm"}
    assert cm.ranges.max() > 100 * np.ptp(cm.traj, axis=0).max()


def test_same_seed_same_files_other_seed_other_data(tmp_path: Path) -> None:
    for name in TARGET_SETS:
        one = write_set(generate(name), tmp_path / "a" / name)
        two = write_set(generate(name), tmp_path / "b" / name)
        for f1, f2 in zip(
            (one.ranges, one.trajectory, one.beacons),
            (two.ranges, two.trajectory, two.beacons),
            strict=True,
        ):
            assert f1.read_bytes() == f2.read_bytes()
    other = generate("outdoor", seed=99)
    assert not np.array_equal(other.ranges[:50], generate("outdoor").ranges[:50])


def test_trajectory_reads_back_exactly(sets: dict[str, TravelSet], tmp_path: Path) -> None:
    ts = sets["clean3d"]
    files = write_set(ts, tmp_path)
    traj = load_timed_trajectory(files.trajectory)
    assert np.array_equal(traj.t, ts.traj_t) and np.array_equal(traj.points, ts.traj)


def test_unknown_set_names_the_sets() -> None:
    with pytest.raises(KeyError, match="outdoor"):
        travel_sets.generate("nowhere")
