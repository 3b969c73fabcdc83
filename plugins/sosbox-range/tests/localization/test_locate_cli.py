"""``sosbox locate`` in process: the bundled M3500 excerpt, and bad inputs (status 2, no output)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sosbox.cli.main import main

M3500 = Path(__file__).resolve().parents[1] / "data" / "m3500_excerpt"
INPUT = M3500 / "M3500_heavy-tailed_Input_excerpt.txt"
TRUTH = M3500 / "M3500_GT_excerpt.txt"


def test_the_m3500_excerpt_is_located_within_its_assumptions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "loc.json"
    argv = ["locate", str(INPUT), "--odometry", str(INPUT), "--every", "10", "--error-bound", "1"]
    assert main([*argv, "--truth", str(TRUTH), "-o", str(out)]) == 0
    printed = capsys.readouterr()
    assert printed.err == ""
    assert "31 of 31 epochs inside" in printed.out
    doc = json.loads(out.read_text())
    assert doc["format"] == "sosbox-range-locate" and doc["format_version"] == 1
    assert doc["settings"]["error_bound"] == 1.0 and doc["settings"]["dim"] == 2
    assert "odometry" in doc["settings"]["motion"]
    epochs, ev = doc["epochs"], doc["evaluation"]
    assert [e["t"] for e in epochs] == [10.0 * k for k in range(31)]  # 0 to 300 s
    assert ev["epochs"] == 31 and ev["contained_fraction"] >= 0.99
    assert sum(1 for e in epochs if e["assumption_violated"]) == 0  # the data meet them here
    assert ev["missed_with_assumptions_met"] == 0
    assert ev["ate"] < 1.0 and ev["median_area"] < 25.0
    gt = {
        int(w[1]): (float(w[2]), float(w[3]))
        for w in (line.split() for line in TRUTH.read_text().splitlines())
        if w and w[0] == "point2"
    }
    for e in epochs:  # the JSON's truth is the file's, and the box holds it when it says so
        assert e["truth"] == list(gt[int(e["t"])])
        inside = bool(np.all(np.array(e["box"]["lo"]) <= e["truth"]))
        inside &= bool(np.all(np.array(e["truth"]) <= np.array(e["box"]["hi"])))
        assert e["contains_truth"] == inside
        assert e["n_ranges"] >= e["tolerated"] + 3


def _beacons_3d(tmp_path: Path) -> Path:
    path = tmp_path / "b3.csv"
    path.write_text("beacon_id,x,y,z\n1,0,0,0\n2,10,0,1\n3,0,10,2\n")
    return path


BAD = {
    "error bound 0": (["--odometry", str(INPUT), "--error-bound", "0"], "--error-bound"),
    "3D beacons": (["--odometry", str(INPUT), "--error-bound", "1", "--beacons", "B3"], "2D"),
    "missing file": (["--odometry", "MISSING", "--error-bound", "1"], "MISSING"),
    "scale interval reversed": (
        ["--odometry", str(INPUT), "--error-bound", "1", "--scale-interval", "1.2", "0.8"],
        "--scale-interval",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_input_is_one_error_line_and_status_2_and_writes_nothing(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    extra, needle = BAD[case]
    extra = [
        str(_beacons_3d(tmp_path))
        if a == "B3"
        else str(tmp_path / "nope.txt")
        if a == "MISSING"
        else a
        for a in extra
    ]
    out = tmp_path / "loc.json"
    assert main(["locate", str(INPUT), *extra, "-o", str(out)]) == 2
    printed = capsys.readouterr()
    lines = printed.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sosbox: error: "), lines
    assert needle.replace("MISSING", "nope.txt") in lines[0]
    assert printed.out == ""
    assert list(tmp_path.glob("loc*")) == []


def test_a_missing_range_log_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "loc.json"
    argv = ["locate", str(tmp_path / "none.txt"), "--speed", "1", "--error-bound", "1"]
    assert main([*argv, "-o", str(out)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sosbox: error: ") and "none.txt" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize(
    "motion", [[], ["--speed", "1", "--odometry", str(INPUT)]], ids=["neither", "both"]
)
def test_the_motion_bound_is_one_of_odometry_or_speed(
    motion: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "loc.json"
    with pytest.raises(SystemExit) as exc:
        main(["locate", str(INPUT), *motion, "--error-bound", "1", "-o", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--odometry" in err and "--speed" in err and "error:" in err
    assert not out.exists()


@pytest.mark.parametrize("window", ["-1", "nan", "inf"])
def test_a_negative_or_non_finite_window_is_a_bad_input(
    window: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Fails today: ``--window -1`` runs with every epoch ``too_few`` (status 1, JSON written);
    ``nan``/``inf`` run the whole localization, then refuse to write with a message about an
    overflow of the coordinates (status 2).  Expected: refused up front, naming --window."""
    out = tmp_path / "loc.json"
    argv = ["locate", str(INPUT), "--speed", "1.5", "--error-bound", "1", "--every", "50"]
    assert main([*argv, "--window", window, "-o", str(out)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sosbox: error: --window"), lines
    assert not out.exists()
