"""The libRSF text parser and the format detection shared by the localization readers."""

from __future__ import annotations

from pathlib import Path

import pytest

from sosbox.errors import DataError
from sosbox_range.io.librsf import detect_format, read_librsf, read_words

EXCERPT = Path(__file__).parents[1] / "data" / "m3500_excerpt"
INPUT = EXCERPT / "M3500_heavy-tailed_Input_excerpt.txt"
FORMATS = {"csv": "c", "librsf": "l", "gtsam": "g"}


def _file(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "f.txt"
    p.write_text(text)
    return p


def test_one_pass_per_type_keeps_lines_and_skips_others(tmp_path: Path) -> None:
    text = "# comment\nrange2 0 5 0.25 1 2 7 0\n\nimu 0 1 2 3\nodom2 1 -1 0.5 0.25 0 0 0\n"
    got = read_librsf(_file(tmp_path, text), ("range2", "odom2", "point2"))
    r, o, p = got["range2"], got["odom2"], got["point2"]
    assert r.lines == [2] and r.numbers["x"].tolist() == [1.0] and r.texts["id"] == ["7"]
    assert o.lines == [5] and o.numbers["vy"].tolist() == [0.5]
    assert o.numbers["turn_rate"].tolist() == [0.25]
    assert len(p) == 0


def test_m3500_excerpt_counts_match_a_plain_split() -> None:
    counts: dict[str, int] = {}
    for line in INPUT.read_text().splitlines():
        if line.strip():
            counts[line.split()[0]] = counts.get(line.split()[0], 0) + 1
    got = read_librsf(INPUT, ("range2", "odom2", "angle"))
    assert {k: len(v) for k, v in got.items() if len(v)} == counts == {"odom2": 300, "range2": 2408}


def test_words_and_detection(tmp_path: Path) -> None:
    assert read_words(_file(tmp_path, "\n a  b\t1 \n#x\n")) == [(2, ["a", "b", "1"])]
    assert detect_format(_file(tmp_path, "t, beacon_id,range\n"), FORMATS, 4) == "csv"
    assert detect_format(_file(tmp_path, "\nodom2 1 2 3\n"), FORMATS, 4) == "librsf"
    assert detect_format(_file(tmp_path, "1 0 2 3.5\n"), FORMATS, 4) == "gtsam"
    with pytest.raises(DataError, match=r"f\.txt, line 1: cannot tell .* \(formats: csv: c; "):
        detect_format(_file(tmp_path, "1 0 2\n"), FORMATS, 4)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("odom2 1 x 0 0\n", r"f\.txt, line 1: odom2 vx 'x' is not a number"),
        ("odom2 1 inf 0 0\n", r"f\.txt, line 1: odom2 vx is 'inf', not a finite number"),
        ("\n\npoint2 1 2\n", r"f\.txt, line 3: point2 needs 3 fields after its type \(t x y\)"),
        ("-1 2 3\n", r"f\.txt, line 1: '-1' is not a libRSF type word"),
    ],
)
def test_bad_lines_are_one_line(tmp_path: Path, text: str, expected: str) -> None:
    with pytest.raises(DataError, match=expected) as info:
        read_librsf(_file(tmp_path, text), ("odom2", "point2"))
    assert "\n" not in str(info.value)


def test_not_a_text_file(tmp_path: Path) -> None:
    p = tmp_path / "f.txt"
    p.write_bytes(b"odom2\x00\xff")
    with pytest.raises(DataError, match=r"f\.txt: not a text"):
        read_librsf(p, ("odom2",))
    with pytest.raises(DataError, match=r"nope\.txt: no such file"):
        read_words(tmp_path / "nope.txt")
