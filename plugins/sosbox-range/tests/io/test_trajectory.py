"""``--trajectory`` interpolation: robot positions at each range's time from a timed path."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import synthetic
from cli_support import BEACONS_2D, Run

from sosbox.errors import DataError
from sosbox_range.io.measurements import (
    Trajectory,
    interpolate_positions,
    load_measurements,
    load_timed_trajectory,
    plaza1,
)

Cli = Callable[..., Run]


def _write(path: Path, header: list[str], rows: list[list[object]]) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows([[repr(v) if isinstance(v, float) else v for v in r] for r in rows])
    return path


def _bare_plaza1(path: Path) -> Path:
    """Plaza1's ranges with their robot position columns dropped (t, beacon_id, range)."""
    with plaza1().ranges.open(newline="") as fh:
        rows = [[r["t"], r["beacon_id"], r["range"]] for r in csv.DictReader(fh)]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "beacon_id", "range"])
        w.writerows(rows)
    return path


def test_plaza1_positions_interpolated_from_its_trajectory_match_the_recorded_ones(
    tmp_path: Path,
) -> None:
    # The recorded robot_x/robot_y of Plaza1 were interpolated linearly from the same
    # ground-truth path when the data set was prepared (its README), independently of
    # this code: the two may differ by floating-point rounding only (a few ulp of
    # coordinates up to ~100 m, i.e. ~1e-14 m), so 1e-9 m is a tolerance with room.
    recorded = load_measurements(plaza1().ranges)
    bare = load_measurements(_bare_plaza1(tmp_path / "bare.csv"), trajectory=plaza1().trajectory)
    assert bare.ids == recorded.ids and bare.dim == 2
    assert bare.outside_span == 0 and bare.n_measurements == 3529
    for a, b in zip(recorded.beacons, bare.beacons, strict=True):
        np.testing.assert_array_equal(a.ranges, b.ranges)
        np.testing.assert_allclose(b.positions, a.positions, rtol=0, atol=1e-9)


def test_interpolation_is_linear_between_the_trajectory_points() -> None:
    # Dyadic values: every expected position is exact in binary floating point.
    path = Trajectory(np.array([0.0, 2.0, 6.0]), np.array([[0.0, 0.0], [4.0, 2.0], [4.0, 10.0]]))
    positions, inside = interpolate_positions(path, [0.0, 1.0, 2.0, 4.0, 5.5, 6.0])
    assert inside.all()
    np.testing.assert_array_equal(
        positions, [[0.0, 0.0], [2.0, 1.0], [4.0, 2.0], [4.0, 6.0], [4.0, 9.0], [4.0, 10.0]]
    )
    path3 = Trajectory(np.array([10.0, 11.0]), np.array([[0.0, 0.0, 0.0], [1.0, -2.0, 8.0]]))
    positions3, _ = interpolate_positions(path3, [10.25])
    np.testing.assert_array_equal(positions3, [[0.25, -0.5, 2.0]])


def test_ranges_outside_the_time_span_are_counted_and_dropped(tmp_path: Path) -> None:
    traj = _write(tmp_path / "traj.csv", ["t", "x", "y"], [[0.0, 0, 0], [2.0, 4, 2], [6.0, 4, 10]])
    rows = [[-1.0, "a", 1.0], [0.0, "a", 2.0], [1.0, "b", 3.0], [6.0, "a", 4.0], [6.5, "b", 5.0]]
    ranges = _write(tmp_path / "r.csv", ["t", "beacon_id", "range"], rows)
    data = load_measurements(ranges, trajectory=traj)
    assert data.outside_span == 2 and data.span == (0.0, 6.0)
    np.testing.assert_array_equal(data.beacon("a").ranges, [2.0, 4.0])
    np.testing.assert_array_equal(data.beacon("a").positions, [[0.0, 0.0], [4.0, 10.0]])
    np.testing.assert_array_equal(data.beacon("b").positions, [[2.0, 1.0]])
    late = _write(tmp_path / "late.csv", ["t", "beacon_id", "range"], [[7.0, "a", 1.0]])
    with pytest.raises(DataError, match=r"all 1 ranges lie outside the time span .*\(t = 0 to 6 s"):
        load_measurements(late, trajectory=traj)


@pytest.mark.parametrize(
    ("rows", "header", "message"),
    [
        ([[0.0, 0, 0], [0.0, 1, 1]], ["t", "x", "y"], r"line 3: t = 0.0 does not increase"),
        ([[0.0, 0, 0], [2.0, 1, 1], [1.0, 2, 2]], ["t", "x", "y"], r"line 4: .*does not increase"),
        (
            [[0.0, 0, 0]],
            ["t", "x", "y"],
            r"1 trajectory point\(s\); interpolating needs at least 2",
        ),
        ([[0, 0], [1, 1]], ["x", "y"], r"missing column t"),
        ([["nan", 0, 0], [1.0, 1, 1]], ["t", "x", "y"], r"line 2"),
    ],
)
def test_unusable_trajectories_are_refused(
    tmp_path: Path, rows: list[list[object]], header: list[str], message: str
) -> None:
    path = _write(tmp_path / "traj.csv", header, rows)
    with pytest.raises(DataError, match=message):
        load_timed_trajectory(path)


def test_unix_times_stay_readable_in_messages(tmp_path: Path) -> None:
    t0 = 1702649123.25
    traj = _write(tmp_path / "traj.csv", ["t", "x", "y"], [[t0, 0, 0], [t0 + 6, 4, 10]])
    late = _write(tmp_path / "late.csv", ["t", "beacon_id", "range"], [[t0 + 7.5, "a", 1.0]])
    with pytest.raises(DataError, match=r"\(t = 1702649123.25 to 1702649129.25 s; ranges from "):
        load_measurements(late, trajectory=traj)


def test_a_file_with_robot_positions_ignores_the_trajectory(tmp_path: Path) -> None:
    far = _write(tmp_path / "traj.csv", ["t", "x", "y"], [[1e6, 0, 0], [2e6, 1, 1]])
    with_positions = load_measurements(plaza1().ranges, trajectory=far)
    assert with_positions.outside_span == 0 and with_positions.n_measurements == 3529


def _timed_files(tmp_path: Path, n: int = 36) -> tuple[Path, Path, Path]:
    """The same noise-free ranges with robot positions, and without them plus a trajectory."""
    pos = synthetic.circle(n)
    full, bare, traj = [], [], []
    for k in range(n):
        traj.append([float(k), *pos[k].tolist()])
        for b, x in BEACONS_2D.items():
            r = float(np.linalg.norm(pos[k] - x))
            full.append([float(k), b, *pos[k].tolist(), r])
            bare.append([float(k), b, r])
    return (
        _write(tmp_path / "full.csv", ["t", "beacon_id", "robot_x", "robot_y", "range"], full),
        _write(tmp_path / "bare.csv", ["t", "beacon_id", "range"], bare),
        _write(tmp_path / "traj.csv", ["t", "x", "y"], traj),
    )


def _beacons(path: Path) -> list[dict[str, object]]:
    beacons = json.loads(path.read_text())["beacons"]
    for b in beacons:
        b.pop("elapsed")
    return list(beacons)


def test_map_with_trajectory_equals_the_map_of_recorded_positions(
    sosbox_cli: Cli, tmp_path: Path
) -> None:
    full, bare, traj = _timed_files(tmp_path)
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert sosbox_cli("map", full, "-o", a, "--min-size", "0.01", "--quiet").returncode == 0
    run = sosbox_cli("map", bare, "--trajectory", traj, "-o", b, "--min-size", "0.01", "--quiet")
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""
    assert _beacons(a) == _beacons(b)
    assert json.loads(b.read_text())["settings"]["trajectory"] == str(traj)


def test_map_warns_once_about_ranges_outside_the_trajectory(
    sosbox_cli: Cli, tmp_path: Path
) -> None:
    _, bare, _ = _timed_files(tmp_path)
    pos = synthetic.circle(36)
    short = _write(
        tmp_path / "short.csv", ["t", "x", "y"], [[float(k), *pos[k].tolist()] for k in range(30)]
    )
    out = tmp_path / "r.json"
    run = sosbox_cli("map", bare, "--trajectory", short, "-o", out, "--min-size", "0.01", "--quiet")
    assert run.returncode == 0, run.stderr
    assert run.stderr.splitlines() == [
        f"sosbox: warning: 18 of 108 ranges lie outside the time span of {short} "
        "(t = 0 to 29 s) and are not used"
    ]
    assert {b["n_measurements"] for b in json.loads(out.read_text())["beacons"]} == {30}


def test_map_refuses_a_bare_ranges_file_without_a_usable_trajectory(
    sosbox_cli: Cli, tmp_path: Path
) -> None:
    _, bare, _ = _timed_files(tmp_path)
    run = sosbox_cli("map", bare, "--quiet")
    assert run.returncode == 2
    assert run.stderr.splitlines() == [
        f"sosbox: error: {bare}: missing columns robot_x, robot_y (a file without robot "
        "positions needs --trajectory; found: t, beacon_id, range)"
    ]
    late = _write(tmp_path / "late.csv", ["t", "x", "y"], [[100.0, 0, 0], [101.0, 1, 1]])
    run = sosbox_cli("map", bare, "--trajectory", late, "--quiet")
    assert run.returncode == 2 and len(run.stderr.splitlines()) == 1
    assert "all 108 ranges lie outside the time span" in run.stderr


@pytest.mark.parametrize(
    ("t", "points", "message"),
    [
        ([0.0, 1.0, 1.0], [[0, 0], [1, 1], [2, 2]], r"not strictly increasing \(point 3"),
        ([0.0], [[0, 0]], r"1 point\(s\)"),
        ([0.0, 1.0], [[0, 0, 0, 0], [1, 1, 1, 1]], "4 coordinates, not 2 or 3"),
        ([0.0, 1.0], [[0, 0], [np.inf, 1]], "must be finite"),
        ([0.0, 1.0], [[0, 0]], r"t must be \(K,\) and points \(K, n\)"),
    ],
)
def test_a_trajectory_built_in_python_is_checked(
    t: list[float], points: list[list[float]], message: str
) -> None:
    with pytest.raises(DataError, match=message):
        Trajectory(np.array(t), np.array(points, dtype=float))
