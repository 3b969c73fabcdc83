"""Odometry logs: CSV, GTSAM DR and libRSF odom2, the distance travelled between two times."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sosbox.errors import DataError
from sosbox_range.io.measurements import plaza1
from sosbox_range.io.odometry import ODOMETRY_FORMATS, read_odometry
from sosbox_range.io.true_path import read_true_path

EXCERPT = Path(__file__).parents[1] / "data" / "m3500_excerpt"
INPUT = EXCERPT / "M3500_heavy-tailed_Input_excerpt.txt"


def _file(tmp_path: Path, text: str, name: str = "o.txt") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_steps_and_travelled(tmp_path: Path) -> None:
    p = _file(tmp_path, "t,distance,delta_heading\n0,0.5,0\n1,2,0.1\n3,1,0\n", "o.csv")
    odo = read_odometry(p)
    assert odo.t.tolist() == [0.0, 1.0, 3.0] and odo.span == (0.0, 3.0)
    assert odo.distance.tolist() == [0.5, 2.0, 1.0]  # distance[0]: before the span
    assert odo.heading_change is not None and odo.heading_change.tolist() == [0.0, 0.1, 0.0]
    assert odo.travelled(0, 1) == 2.0
    assert odo.travelled(0.5, 2) == pytest.approx(1.0 + 0.5)  # half a step, a quarter of one
    assert odo.travelled(2, 0.5) == pytest.approx(1.5)
    assert odo.travelled(0.5, 2, whole_steps=True) == 3.0
    assert odo.travelled(1, 1) == 0.0
    got = odo.travelled_between(np.array([-1.0, 0.0, 1.0]), np.array([1.0, 3.0, 3.5]))
    assert np.isnan(got[0]) and got[1] == 3.0 and np.isnan(got[2])
    assert odo.covers([-0.1, 0, 3, 3.1]).tolist() == [False, True, True, False]
    with pytest.raises(DataError, match=r"o\.csv: t = -1 to 2 s is not within .* \(0 to 3 s\)"):
        odo.travelled(-1, 2)


def test_csv_without_heading(tmp_path: Path) -> None:
    odo = read_odometry(_file(tmp_path, "distance,t\n1,5\n2,6\n", "o.csv"))
    assert odo.heading_change is None and odo.travelled(5, 6) == 2.0


def test_gtsam_dr_reads(tmp_path: Path) -> None:
    odo = read_odometry(_file(tmp_path, "0 0.1 0\n0.2 0.3 0.05\n0.4\t0.2  -0.05\n"))
    assert odo.distance.tolist() == [0.1, 0.3, 0.2]
    assert odo.heading_change is not None and odo.heading_change.tolist() == [0.0, 0.05, -0.05]
    assert odo.travelled(0, 0.4) == pytest.approx(0.5)


def test_librsf_odom2_is_the_motion_since_the_previous_time(tmp_path: Path) -> None:
    text = "range2 0 5 0.25 1 1 7 0\nodom2 1 3 4 0.5 0 0 0\nodom2 3 0 -2 0 0 0 0\n"
    odo = read_odometry(_file(tmp_path, text))
    assert odo.t.tolist() == [0.0, 1.0, 3.0]  # the first step starts at the range at t = 0
    assert odo.distance.tolist() == [0.0, 5.0, 4.0]
    assert odo.heading_change is not None and odo.heading_change.tolist() == [0.0, 0.5, 0.0]
    alone = read_odometry(_file(tmp_path, text.split("\n", 1)[1], "b.txt"))
    assert alone.t.tolist() == [1.0, 3.0] and alone.distance.tolist() == [0.0, 4.0]


def test_m3500_excerpt_matches_a_plain_split() -> None:
    rows = [ln.split() for ln in INPUT.read_text().splitlines() if ln.strip()]
    start = min(float(r[1]) for r in rows)
    total, previous = 0.0, start
    for r in rows:
        if r[0] == "odom2":
            total += math.hypot(float(r[2]), float(r[3])) * (float(r[1]) - previous)
            previous = float(r[1])
    odo = read_odometry(INPUT)
    assert len(odo) == 1 + sum(r[0] == "odom2" for r in rows) == 301
    assert odo.travelled(*odo.span) == pytest.approx(total, rel=1e-12)
    truth = read_true_path(EXCERPT / "M3500_GT_excerpt.txt")
    true_length = float(np.sum(np.hypot(*np.diff(truth.xy, axis=0).T)))
    assert true_length == 300.0  # unit steps; the odometry is within 5 % of it
    assert abs(total - true_length) < 0.05 * true_length


def test_plaza1_odometry_reads() -> None:
    path = plaza1().ranges.parent / "odometry.csv"
    if not path.is_file():
        pytest.skip("odometry.csv is not bundled with the Plaza1 data set")
    odo = read_odometry(path)
    assert len(odo) == 9657 and odo.heading_change is not None
    assert 1800 < odo.travelled(*odo.span) < 2000  # the path is about 1.9 km


def test_formats_registry_names() -> None:
    assert set(ODOMETRY_FORMATS) == {"csv", "librsf", "gtsam"}


@pytest.mark.parametrize(
    ("text", "fmt", "expected"),
    [
        ("t,distance\n0,1\n2,1\n1,1\n", None, r"o\.txt, line 4: t = 1\.0 does not increase"),
        ("t,distance\n0,1\n1,-1\n", None, r"o\.txt, line 3: distance -1\.0 is negative"),
        ("t,distance\n0,1\n", None, r"o\.txt: 1 odometry row\(s\); a motion bound needs"),
        ("0 1 0\n1 x 0\n", None, r"o\.txt, line 2: distance 'x' is not a number"),
        ("0 1 0\n1 1\n", None, r"o\.txt, line 2: 2 fields, a GTSAM odometry row has 3"),
        ("odom2 1 1 0 0\nodom2 2 1 0\n", None, r"o\.txt, line 2: odom2 needs 4 fields"),
        ("odom2 2 1 0 0\nodom2 1 1 0 0\n", None, r"o\.txt, line 2: t = 1\.0 does not increase"),
        ("range2 0 5 0.25 1 1 7\n", None, r"o\.txt: no odom2 lines"),
        ("  \n\n", None, r"o\.txt: the file is empty"),
        ("t;distance\n", None, r"o\.txt, line 1: cannot tell the format of 't;distance'"),
    ],
)
def test_bad_input_is_one_line(tmp_path: Path, text: str, fmt: str | None, expected: str) -> None:
    with pytest.raises(DataError, match=expected) as info:
        read_odometry(_file(tmp_path, text), fmt)
    assert "\n" not in str(info.value)
