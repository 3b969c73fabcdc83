"""read_table: the columns of a CSV file, parsed and checked once, row by row."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sosbox.cli.files import read_parameters, read_table
from sosbox.errors import DataError


def _csv(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "t.csv"
    path.write_text(text, encoding="utf-8")
    return path


def test_columns_come_back_typed_in_row_order(tmp_path: Path) -> None:
    path = _csv(tmp_path, "id, a ,b,skip\n x ,1.5,-2,?\n\ny,3e2,0,?\n")
    table = read_table(path, ["id", "a", "b"], text=("id",))
    assert table.header == ["id", "a", "b", "skip"]
    assert table.lines == [2, 4]
    assert table.texts == {"id": ["x", "y"]}
    assert np.array_equal(table.numbers["a"], [1.5, 300.0])
    assert np.array_equal(table.numbers["b"], [-2.0, 0.0])


def test_a_layout_chooses_the_columns_from_the_header(tmp_path: Path) -> None:
    path = _csv(tmp_path, "a,z\n1,2\n")
    table = read_table(path, lambda h: (["a", *(["z"] if "z" in h else [])], ""))
    assert set(table.numbers) == {"a", "z"}
    with pytest.raises(DataError, match=r"missing column q \(because; found: a, z\)"):
        read_table(path, lambda h: (["q"], "because; "))


NEGATIVE = lambda v, t: f"{t} < 0" if v < 0 else None  # noqa: E731


@pytest.mark.parametrize(
    ("text", "kwargs", "message"),
    [
        ("a\n\n1_0\n", {}, r"line 3: a '1_0' is not a number \(digit separators"),
        ("a\ninf\n", {}, r"line 2: a is 'inf', not a finite number"),
        ("a,b\n ,1\n", {"empty": {"a": "is empty"}}, r"line 2: a is empty"),
        ("a\n5e3\n", {"max_abs": 1e3, "too_large": " (max 1e3)"}, r"a 5e3 is too large \(max"),
        ("a\n1e-310\n", {"normal": True}, r"line 2: a 1e-310 is subnormal"),
        ("a\n1\n-1\n", {"checks": {"a": NEGATIVE}}, r"line 3: -1 < 0"),
        ("a,b\n1\n", {}, r"line 2: 1 fields, the header has 2"),
    ],
)  # fmt: skip
def test_the_first_bad_field_is_named_with_its_line(
    tmp_path: Path, text: str, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(DataError, match=message):
        read_table(_csv(tmp_path, text), ["a"], **kwargs)  # type: ignore[arg-type]


def test_fields_are_checked_row_by_row_then_column_by_column(tmp_path: Path) -> None:
    path = _csv(tmp_path, "a,b\n1,x\ny,2\n")
    with pytest.raises(DataError, match="line 2: b 'x'"):
        read_table(path, ["a", "b"])
    with pytest.raises(DataError, match="line 2: b 'x'"):
        read_table(path, ["b", "a"])


def test_read_parameters_stacks_the_named_columns(tmp_path: Path) -> None:
    path = _csv(tmp_path, "r,p\n1,2\n3,4\n")
    assert np.array_equal(read_parameters(path, ["p", "r"]), [[2.0, 1.0], [4.0, 3.0]])
    with pytest.raises(DataError, match="no measurements"):
        read_parameters(_csv(tmp_path, "p\n"), ["p"])
