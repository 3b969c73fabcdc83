"""``sosbox calibrate``: robust to a bad surveyed beacon; auto outliers; trajectory; config.

Expectations are independent of the code under test: the true scale the
synthetic ranges were read with, the beacons given gross outliers, a
brute-force count of violated bands at every candidate scale, and a
brute-force search over subsets of intervals.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import synthetic
from bad_input_support import assert_refused_in_process, run_in_process

from sosbox.plugin_api import DataError
from sosbox_range.io.measurements import load_measurements, load_truth
from sosbox_range.mapping.calibration import BeaconScale, calibrate, calibration_parameters
from sosbox_range.mapping.calibration_consensus import consensus, fewest_violated

TRUE_SCALE = 0.934
E = 0.3
BEACONS = {
    "A": np.array([3.137, -2.281]),
    "B": np.array([-6.412, 4.873]),
    "C": np.array([7.5, 6.2]),
    "D": np.array([-4.0, -7.3]),
    "E": np.array([0.6, 9.1]),
}
BAD = ("B", "D")  # 25 % gross outliers


def _ranges(pos: np.ndarray, x: np.ndarray, share: float, rng: np.random.Generator) -> np.ndarray:
    """``(d + noise) / s``, ``|noise| <= 0.9 E``, a ``share`` of them uniform in [0, 40]."""
    d = synthetic.ranges(pos, x)
    r = (d + rng.uniform(-0.9 * E, 0.9 * E, d.shape)) / TRUE_SCALE
    wrong = rng.choice(d.size, int(share * d.size), replace=False)
    r[wrong] = rng.uniform(0.0, 40.0, wrong.size)
    return np.asarray(r, dtype=np.float64)


def _two_bad(tmp_path: Path, n: int = 50) -> tuple[Path, Path]:
    """Five surveyed beacons, 4 % outliers on three, 25 % on the two of :data:`BAD`."""
    rng = np.random.default_rng(7)
    pos = np.concatenate([synthetic.circle(n), synthetic.lawnmower(n)])
    r = {b: _ranges(pos, x, 0.25 if b in BAD else 0.04, rng) for b, x in BEACONS.items()}
    return (
        synthetic.write_measurements(tmp_path / "ranges.csv", pos, BEACONS, r),
        synthetic.write_truth(tmp_path / "surveyed.csv", BEACONS),
    )


# -- a bad surveyed beacon -------------------------------------------------------------------


def test_every_leave_one_out_calibrates_and_drops_the_bad_beacons(tmp_path: Path) -> None:
    ranges, surveyed = _two_bad(tmp_path, n=30)
    data, truth = load_measurements(ranges), load_truth(surveyed)
    for left in BEACONS:
        chosen = [b for b in BEACONS if b != left]
        if left == "A":  # what every run did before: the bad beacons fail the intersection
            with pytest.raises(DataError, match="inconsistent calibration"):
                calibrate(data, truth, E, 0.08, beacons=chosen, robust=False)
        cal = calibrate(data, truth, E, 0.08, beacons=chosen)
        assert cal.lo <= TRUE_SCALE <= cal.hi, left
        assert {d.id for d in cal.dropped} == set(BAD) - {left}
        assert {b.id for b in cal.per_beacon if not b.kept} == set(BAD) - {left}
        assert all("no scale in [0.8, 1.2] fits it" in d.why for d in cal.dropped)


def test_the_cli_reports_the_dropped_beacons(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ranges, surveyed = _two_bad(tmp_path)
    out = tmp_path / "cal.json"
    argv = [str(ranges), "--beacons", str(surveyed), "--error-bound", str(E)]
    status, err = run_in_process("calibrate", [*argv, "--outliers", "0.08", "-o", str(out)], capsys)
    assert status == 0, err
    assert sorted(err) == [
        f"sosbox: warning: surveyed beacon '{b}' dropped: no scale in [0.8, 1.2] fits it"
        for b in BAD
    ]
    doc = json.loads(out.read_text())
    assert doc["format_version"] == 2
    assert set(doc["dropped"]) == set(BAD) and doc["kept"] == ["A", "C", "E"]
    assert all(doc["per_beacon"][b]["kept"] is (b not in BAD) for b in BEACONS)
    assert doc["scale"]["lo"] <= TRUE_SCALE <= doc["scale"]["hi"]


def _scale(beacon: str, lo: float | None, hi: float | None) -> BeaconScale:
    return BeaconScale(beacon, lo, hi, 1, 100, 5, True, 0.0)


def _brute_largest(intervals: dict[str, tuple[float, float]]) -> tuple[int, set[frozenset[str]]]:
    """The size of the largest subsets sharing a point, and all the maximal ones of that size."""
    for size in range(len(intervals), 0, -1):
        found = {
            frozenset(group)
            for group in itertools.combinations(intervals, size)
            if max(intervals[b][0] for b in group) <= min(intervals[b][1] for b in group)
        }
        if found:
            return size, found
    return 0, set()


def test_consensus_keeps_the_largest_agreeing_group_found_by_brute_force() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 7))
        lo = np.round(rng.uniform(0.9, 1.0, n), 2)  # rounded: ties and touching ends happen
        intervals = {
            f"b{k}": (float(lo[k]), float(lo[k] + rng.choice([0.0, 0.02, 0.05]))) for k in range(n)
        }
        scales = [_scale(b, *iv) for b, iv in intervals.items()]
        size, groups = _brute_largest(intervals)
        if len(groups) > 1:
            with pytest.raises(DataError, match=f"no majority: {len(groups)} groups of {size}"):
                consensus(scales, 1, (0.8, 1.2))
            continue
        (group,) = groups
        agreed = consensus(scales, 1, (0.8, 1.2))
        assert set(agreed.kept) == group
        assert agreed.lo == max(intervals[b][0] for b in group)
        assert agreed.hi == min(intervals[b][1] for b in group)
        assert {d.id for d in agreed.dropped} == set(intervals) - group


def test_consensus_refuses_too_few_agreeing_beacons() -> None:
    scales = [_scale("A", 0.90, 0.91), _scale("B", None, None), _scale("C", 0.905, 0.92)]
    assert consensus(scales, 2, (0.8, 1.2)).kept == ("A", "C")
    with pytest.raises(
        DataError, match=r"only 2 of 3 beacons agree, fewer than the minimum 3; 'B'"
    ):
        consensus(scales, 3, (0.8, 1.2))
    none_fit = r"fits beacon 'B' \(at most 5 of 100 outliers\) nor any of the other 1"
    with pytest.raises(DataError, match=none_fit):
        consensus([scales[1], _scale("D", None, None)], 1, (0.8, 1.2))


# -- --outliers auto -------------------------------------------------------------------------


def _brute_fewest(params: np.ndarray, lo: float, hi: float) -> int:
    """The fewest bands violated, over every candidate s (the ends of each band's interval).

    The count is piecewise constant in s and lowest on a closed piece, which
    begins at a band's lower end or at ``lo``: so the candidates are exhaustive.
    """
    rows = [tuple(Fraction(v) for v in row) for row in params.tolist()]
    candidates = {Fraction(lo), Fraction(hi)}
    candidates |= {(d_lo - e) / r for r, e, d_lo, _ in rows if r > 0}
    candidates |= {(d_hi + e) / r for r, e, _, d_hi in rows if r > 0}
    best = len(rows)
    for s in candidates:
        if Fraction(lo) <= s <= Fraction(hi):
            bad = sum(s * r + e - d_lo < 0 or d_hi + e - s * r < 0 for r, e, d_lo, d_hi in rows)
            best = min(best, bad)
    return best


@pytest.mark.parametrize("interval", [(0.8, 1.2), (0.94, 1.2), (0.5, 0.6)])
def test_auto_fewest_count_equals_a_brute_force_count(interval: tuple[float, float]) -> None:
    rng = np.random.default_rng(11)
    pos = synthetic.circle(40)
    for x in BEACONS.values():
        r = _ranges(pos, x, 0.2, rng)
        r[:2] = 0.0  # two zero ranges: inside the band only within E of the beacon
        params = calibration_parameters(pos, r, x, E)
        fewest, witness = fewest_violated(params, interval)
        assert fewest == _brute_fewest(params, *interval)
        grid = np.linspace(*interval, 2001)
        counts = [np.sum((s * r + E < params[:, 2]) | (params[:, 3] + E < s * r)) for s in grid]
        assert min(counts) >= fewest
        assert interval[0] <= witness <= interval[1]


def test_auto_outliers_tolerate_the_fewest_plus_a_margin(tmp_path: Path) -> None:
    ranges, surveyed = _two_bad(tmp_path, n=20)
    data, truth = load_measurements(ranges), load_truth(surveyed)
    cal = calibrate(data, truth, E, auto_outliers=1.0, beacons=["A", "C", "E"])
    assert cal.lo <= TRUE_SCALE <= cal.hi and not cal.dropped
    for b in cal.per_beacon:
        beacon = data.beacon(b.id)
        params = calibration_parameters(beacon.positions, beacon.ranges, truth[b.id], E)
        c = _brute_fewest(params, 0.8, 1.2)
        assert b.fewest_violated == c
        assert b.outliers_tolerated == c + math.ceil(math.sqrt(c + 1))
    assert cal.settings["outliers"] == {"mode": "auto", "K": 1.0}


def test_cli_auto_outliers_k(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ranges, surveyed = _two_bad(tmp_path)
    out = tmp_path / "cal.json"
    argv = [str(ranges), "--beacons", str(surveyed), "--error-bound", str(E), "-o", str(out)]
    status, err = run_in_process("calibrate", [*argv, "--outliers", "auto:3", "--quiet"], capsys)
    assert status == 0, err
    doc = json.loads(out.read_text())
    for entry in doc["per_beacon"].values():
        c = entry["fewest_violated"]
        assert entry["outliers_tolerated"] == c + math.ceil(3 * math.sqrt(c + 1))
    assert doc["settings"]["outliers"] == {"mode": "auto", "K": 3.0}


# -- --trajectory ----------------------------------------------------------------------------


def _bare(full: Path, tmp_path: Path) -> tuple[Path, Path]:
    """The ranges of ``full`` without robot positions, and the trajectory they lie on."""
    with full.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    bare, traj = tmp_path / "bare.csv", tmp_path / "traj.csv"
    with bare.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "beacon_id", "range"])
        w.writerows([[r["t"], r["beacon_id"], r["range"]] for r in rows])
    with traj.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "x", "y"])
        w.writerows([[r["t"], r["robot_x"], r["robot_y"]] for r in rows])
    return bare, traj


def test_cli_trajectory_gives_the_calibration_of_recorded_positions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ranges, surveyed = _two_bad(tmp_path, n=20)
    bare, traj = _bare(ranges, tmp_path)
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    argv = ["--beacons", str(surveyed), "--error-bound", str(E), "--outliers", "0.3", "--quiet"]
    assert run_in_process("calibrate", [str(ranges), *argv, "-o", str(a)], capsys)[0] == 0
    status, err = run_in_process(
        "calibrate", [str(bare), *argv, "--trajectory", str(traj), "-o", str(b)], capsys
    )
    assert (status, err) == (0, [])
    doc_a, doc_b = json.loads(a.read_text()), json.loads(b.read_text())
    assert doc_b["scale"] == doc_a["scale"] and doc_b["inputs"]["trajectory"] == str(traj)
    ws = tmp_path
    assert_refused_in_process(
        "calibrate",
        [str(bare), *argv[:-1]],
        ws,
        f"{bare}: missing columns robot_x, robot_y (a file without robot positions needs "
        "--trajectory; found: t, beacon_id, range)",
        capsys,
    )


# -- [calibrate] in --config -----------------------------------------------------------------


def test_config_section_and_flags_over_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ranges, surveyed = _two_bad(tmp_path, n=20)
    config = tmp_path / "settings.toml"
    config.write_text(
        'verify = "exact"\n[map]\nerror_bound = 9.0\n'
        f'[calibrate]\nbeacons = "{surveyed}"\nerror_bound = {E}\noutliers = "auto"\n'
        'beacon = ["A", "C"]\nresolution = 0.001\nmin_beacons = 2\n'
    )
    out = tmp_path / "cal.json"
    status, err = run_in_process(
        "calibrate", [str(ranges), "--config", str(config), "-o", str(out), "--quiet"], capsys
    )
    assert status == 0, err
    settings = json.loads(out.read_text())["settings"]
    assert settings["error_bound"] == E and settings["beacons"] == ["A", "C"]
    assert settings["outliers"] == {"mode": "auto", "K": 1.0} and settings["verify"] == "exact"
    assert settings["resolution"] == 0.001 and settings["min_beacons"] == 2
    flags = ["--error-bound", "0.5", "--beacon", "E", "--outliers", "0.1", "--verify", "margin"]
    argv = [str(ranges), "--config", str(config), "-o", str(out), "--quiet", *flags]
    status, err = run_in_process("calibrate", [*argv, "--min-beacons", "1"], capsys)
    assert status == 0, err
    settings = json.loads(out.read_text())["settings"]
    assert settings["error_bound"] == 0.5 and settings["beacons"] == ["E"]
    assert settings["outlier_fraction"] == 0.1 and settings["outliers"] is None
    assert settings["verify"] == "margin" and settings["min_beacons"] == 1


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("error_bnd = 1.0", "unknown [calibrate] option 'error_bnd'"),
        ('error_bound = "one"', "[calibrate] error_bound: the error bound must be a number"),
        ("outliers = 2.0", "[calibrate] outliers: "),
        ('outliers = "auto:x"', "[calibrate] outliers: auto:K needs a number K >= 0"),
        ("min_beacons = 0", "[calibrate] min_beacons: must be an integer >= 1"),
        ("robust = 1", "[calibrate] robust: must be true or false"),
        ("scale_interval = [1.2, 0.8]", "[calibrate] scale_interval: "),
        ('beacon = "A"', "[calibrate] beacon: must be a list of beacon ids"),
    ],
)
def test_config_section_refuses_bad_values(
    tmp_path: Path, table: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    ranges, surveyed = _two_bad(tmp_path, n=10)
    config = tmp_path / "settings.toml"
    bound = "" if table.startswith("error_bound") else "error_bound = 0.3\n"
    config.write_text(f'[calibrate]\nbeacons = "{surveyed}"\n{bound}{table}\n')
    argv = [str(ranges), "--config", str(config), "--quiet"]
    assert_refused_in_process("calibrate", argv, tmp_path, message, capsys)


def test_missing_surveyed_beacons_and_error_bound_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ranges, surveyed = _two_bad(tmp_path, n=10)
    no_bound = [str(ranges), "--beacons", str(surveyed)]
    needs = "sosbox calibrate needs --error-bound (or error_bound under [calibrate])"
    assert_refused_in_process("calibrate", no_bound, tmp_path, needs, capsys)
    needs = "sosbox calibrate needs --beacons (or beacons under [calibrate])"
    assert_refused_in_process(
        "calibrate", [str(ranges), "--error-bound", "1"], tmp_path, needs, capsys
    )
