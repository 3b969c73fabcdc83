"""Range logs for localization: CSV, libRSF range2 and GTSAM TD text, detection, bad lines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sosbox.errors import DataError
from sosbox_range.io.measurements import plaza1
from sosbox_range.io.range_log import INPUT_FORMATS, read_range_log

EXCERPT = Path(__file__).parents[1] / "data" / "m3500_excerpt"
INPUT = EXCERPT / "M3500_heavy-tailed_Input_excerpt.txt"


def _file(tmp_path: Path, text: str, name: str = "log.txt") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_reads_and_sorts_stably(tmp_path: Path) -> None:
    p = _file(tmp_path, "beacon_id,t,range,extra\nb,2.5,3.0,x\na,1.0,4.5,y\nc,2.5,0,z\n", "r.csv")
    log = read_range_log(p)
    assert log.t.tolist() == [1.0, 2.5, 2.5]
    assert log.beacon_ids == ("a", "b", "c")  # b before c: equal times keep file order
    assert log.ranges.tolist() == [4.5, 3.0, 0.0]
    assert log.beacon_positions is None and log.source == str(p)


def test_gtsam_td_reads(tmp_path: Path) -> None:
    p = _file(tmp_path, "10.5 0 6 12.25\n\n10.0   0\t1  3.5\n")
    log = read_range_log(p)
    assert log.t.tolist() == [10.0, 10.5]
    assert log.beacon_ids == ("1", "6")
    assert log.ranges.tolist() == [3.5, 12.25]
    assert read_range_log(p, "gtsam").beacon_ids == log.beacon_ids


def test_librsf_reads_positions_and_skips_other_types(tmp_path: Path) -> None:
    text = (
        "odom2 1 -1 0 0 0.1 0.1 0.1\n"
        "range2 2 5.5 0.25 1.5 -2 7 0\n"
        "range2 1 4.0 0.25 3 4 9 0\n"
        "range2 2 -0.5 0.25 3 4 9 0\n"
        "point2 1 0 0 0 0 0 0\n"
    )
    log = read_range_log(_file(tmp_path, text))
    assert log.t.tolist() == [1.0, 2.0]
    assert log.beacon_ids == ("9", "7")
    assert log.ranges.tolist() == [4.0, 5.5]
    assert log.beacon_positions == {"7": (1.5, -2.0), "9": (3.0, 4.0)}
    assert log.dropped_negative == 1


def test_plaza1_ranges_read() -> None:
    log = read_range_log(plaza1().ranges)
    assert len(log) == 3529
    assert sorted(log.ids) == ["0", "1", "5", "6"]
    assert np.all(np.diff(log.t) >= 0)


def test_m3500_excerpt_ranges_match_a_plain_split() -> None:
    rows = [ln.split() for ln in INPUT.read_text().splitlines() if ln.startswith("range2")]
    kept = [r for r in rows if float(r[2]) >= 0]
    log = read_range_log(INPUT)
    assert len(log) == len(kept) and log.dropped_negative == len(rows) - len(kept) == 1
    assert len(log.ids) == 8
    assert log.beacon_positions is not None
    assert log.beacon_positions["1"] == (float(rows[0][4]), float(rows[0][5]))
    assert sorted(log.ranges.tolist()) == sorted(float(r[2]) for r in kept)


def test_formats_registry_names() -> None:
    assert set(INPUT_FORMATS) == {"csv", "librsf", "gtsam"}


@pytest.mark.parametrize(
    ("text", "fmt", "expected"),
    [
        ("t,beacon_id,range\n1,a,abc\n", None, r"r\.txt, line 2: range 'abc' is not a number"),
        ("t,beacon_id,range\n1,a,-1\n", None, r"r\.txt, line 2: range -1 is negative"),
        ("1 0 2 3\n\n1 0 2 x\n", None, r"r\.txt, line 3: range 'x' is not a number"),
        ("1 0 2 -3\n", "gtsam", r"r\.txt, line 1: range -3 is negative"),
        ("1 0 2\n", "gtsam", r"r\.txt, line 1: 3 fields, a GTSAM range row has 4"),
        ("range2 0 5 0.25 1 1 7\nrange2 1 5 0.25 1\n", None, r"line 2: range2 needs 6 fields"),
        ("range2 0 5 0.25 1 1 7\nrange2 1 5 0.25 1 2 7\n", None, r"line 2: module 7 is at 1, 2"),
        ("range2 0 5 0.25 1 1 7\n12 x\n", None, r"line 2: '12' is not a libRSF type word"),
        ("odom2 1 1 0 0 0 0 0\n", None, r"r\.txt: no range2 lines"),
        ("", None, r"r\.txt: the file is empty"),
        ("1 2\n", None, r"r\.txt, line 1: cannot tell the format of '1 2' \(formats: csv: "),
        ("1 0 2 3\n", "tsv", r"unknown range log format 'tsv' \(formats: csv, librsf, gtsam\)"),
    ],
)
def test_bad_input_is_one_line(tmp_path: Path, text: str, fmt: str | None, expected: str) -> None:
    with pytest.raises(DataError, match=expected) as info:
        read_range_log(_file(tmp_path, text, "r.txt"), fmt)
    assert "\n" not in str(info.value)
