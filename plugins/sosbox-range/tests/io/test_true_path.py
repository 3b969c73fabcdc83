"""True paths: CSV t,x,y[,heading] and libRSF point2/angle lines; interpolation and span."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sosbox.errors import DataError
from sosbox_range.io.measurements import plaza1
from sosbox_range.io.true_path import PATH_FORMATS, read_true_path

GT = Path(__file__).parents[1] / "data" / "m3500_excerpt" / "M3500_GT_excerpt.txt"


def _file(tmp_path: Path, text: str, name: str = "p.txt") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_path_interpolates_and_is_nan_outside(tmp_path: Path) -> None:
    path = read_true_path(_file(tmp_path, "t,x,y\n0,0,0\n2,4,-2\n3,4,0\n", "p.csv"))
    assert path.heading is None and path.span == (0.0, 3.0)
    got = path.at([0.5, 2.5, 3.0, -0.1, 3.1])
    np.testing.assert_allclose(got[:3], [[1.0, -0.5], [4.0, -1.0], [4.0, 0.0]])
    assert np.isnan(got[3:]).all()
    assert path.covers([-0.1, 0, 3, 3.1]).tolist() == [False, True, True, False]


def test_csv_heading_column(tmp_path: Path) -> None:
    path = read_true_path(_file(tmp_path, "t,x,y,heading\n0,0,0,0.5\n1,1,0,1.5\n", "p.csv"))
    assert path.heading is not None and path.heading.tolist() == [0.5, 1.5]


def test_librsf_points_and_angles(tmp_path: Path) -> None:
    text = "point2 0 0 0 0 0 0 0\nangle 1 1.5 0\npoint2 1 2 1 0 0 0 0\nangle 0 3.0 0\n"
    path = read_true_path(_file(tmp_path, text))
    assert path.t.tolist() == [0.0, 1.0] and path.xy.tolist() == [[0.0, 0.0], [2.0, 1.0]]
    assert path.heading is not None and path.heading.tolist() == [3.0, 1.5]
    no_angle = read_true_path(_file(tmp_path, "point2 0 0 0\npoint2 1 2 1\n", "q.txt"))
    assert no_angle.heading is None


def test_m3500_excerpt_truth_matches_a_plain_split() -> None:
    rows = [ln.split() for ln in GT.read_text().splitlines() if ln.startswith("point2")]
    path = read_true_path(GT)
    assert len(path) == len(rows) == 301
    assert path.xy[4].tolist() == [float(rows[4][2]), float(rows[4][3])] == [3.0, 1.0]
    assert path.heading is not None and path.heading[3] == pytest.approx(1.5 * np.pi)


def test_plaza1_trajectory_reads() -> None:
    path = read_true_path(plaza1().trajectory)
    assert len(path) == 9658 and path.heading is not None


def test_formats_registry_names() -> None:
    assert set(PATH_FORMATS) == {"csv", "librsf"}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("t,x,y\n0,0,0\n0,1,1\n", r"p\.txt, line 3: t = 0\.0 does not increase"),
        ("t,x,y\n0,0,0\n", r"p\.txt: 1 path point\(s\); a path needs at least 2"),
        ("t,x\n0,0\n1,1\n", r"p\.txt: missing column y"),
        ("point2 0 0 0\npoint2 1 2\n", r"p\.txt, line 2: point2 needs 3 fields"),
        ("point2 0 0 0\npoint2 1 2 1\nangle 0 1\n", r"p\.txt, line 2: the angle lines must give"),
        ("range2 0 5 0.25 1 1 7\n", r"p\.txt: no point2 lines"),
        ("1 2 3\n", r"p\.txt, line 1: cannot tell the format"),
    ],
)
def test_bad_input_is_one_line(tmp_path: Path, text: str, expected: str) -> None:
    with pytest.raises(DataError, match=expected) as info:
        read_true_path(_file(tmp_path, text))
    assert "\n" not in str(info.value)
