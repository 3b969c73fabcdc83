"""``sosbox map --format csv`` keeps beacon ids text: ``007`` reads back as ``007``, not 7.

Text cells are quoted and numbers are not (``csv.QUOTE_NONNUMERIC``), so the
csv module reads the file back typed; pandas infers types regardless of
quotes, so the documented ``pandas.read_csv`` call names the text columns.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pytest
import synthetic
from cli_support import run_sosbox

#: Ids a type-guessing reader takes for numbers (7, 1000.0, 42, infinity, not a number).
IDS = ("007", "1e3", "42", "inf", "nan")
TEXT = ("id", "method", "status", "contains_truth", "message")


@pytest.fixture(scope="module")
def result_csv(tmp_path_factory: pytest.TempPathFactory) -> str:
    """The CSV result of five beacons with numeric-looking ids, one of them empty."""
    t = tmp_path_factory.mktemp("ids")
    beacons = {i: np.array([3.0 * k - 6.0, 1.5 * k - 2.0]) for k, i in enumerate(IDS)}
    pos = synthetic.circle(30)
    ranges = {i: synthetic.ranges(pos, x) for i, x in beacons.items()}
    ranges["nan"] = ranges["nan"] + 3.0 * (np.arange(len(pos)) % 2)  # inconsistent: empty
    data = synthetic.write_measurements(t / "ranges.csv", pos, beacons, ranges)
    truth = synthetic.write_truth(t / "truth.csv", beacons)
    out = t / "r.csv"
    exact = ("--model", "range", "--error-bound", "0", "--min-size", "0.05")
    run = run_sosbox("map", data, "--truth", truth, *exact, "-o", out, "--quiet")
    assert run.returncode == 1, run.stderr  # the inconsistent beacon: no resolved box
    return out.read_text()


def test_the_csv_module_reads_ids_and_messages_back_as_text(result_csv: str) -> None:
    rows = list(csv.DictReader(io.StringIO(result_csv)))
    assert [r["id"] for r in rows] == list(IDS)
    typed = list(csv.reader(io.StringIO(result_csv), quoting=csv.QUOTE_NONNUMERIC))
    head, body = typed[0], typed[1:]
    for values in body:
        cells = dict(zip(head, values, strict=True))
        assert all(isinstance(cells[c], str) for c in TEXT), cells
        assert isinstance(cells["n_measurements"], float) and cells["n_measurements"] == 30
    assert [dict(zip(head, v, strict=True))["id"] for v in body] == list(IDS)
    assert [dict(zip(head, v, strict=True))["message"] for v in body][:4] == [""] * 4


def test_text_cells_are_quoted_and_numbers_are_not(result_csv: str) -> None:
    first = result_csv.splitlines()[1]
    assert first.startswith('"007","sosbox","ok",') and first.endswith(',"true",""')
    cells = next(csv.reader([first]))
    assert float(cells[3]) == float(first.split(",")[3])  # lo_x unquoted, every digit
    empty = next(r for r in csv.DictReader(io.StringIO(result_csv)) if r["id"] == "nan")
    assert empty["status"] == "empty" and empty["lo_x"] == empty["size"] == ""
    assert ',"nan","sosbox","empty",' not in result_csv and result_csv.count('"nan"') == 1


def test_pandas_as_documented_keeps_the_ids(result_csv: str) -> None:
    pd = pytest.importorskip("pandas")
    df = pd.read_csv(
        io.StringIO(result_csv),
        dtype={"id": str, "message": str},
        keep_default_na=False,  # else an id "nan" or "NA" is read as missing
        na_values=[""],
    ).fillna({"message": ""})
    assert df["id"].tolist() == list(IDS)
    assert df["message"].tolist()[:4] == [""] * 4
    assert df["lo_x"].dtype == np.float64 and df["n_measurements"].tolist() == [30] * 5


def test_the_documented_snippet_is_the_tested_one() -> None:
    docs = (Path(__file__).resolve().parents[4] / "docs" / "range-mapping.md").read_text()
    snippet = (
        'pd.read_csv("out/plaza1.csv", dtype={"id": str, "message": str},\n'
        '                 keep_default_na=False, na_values=[""]).fillna({"message": ""})'
    )
    assert snippet in docs
