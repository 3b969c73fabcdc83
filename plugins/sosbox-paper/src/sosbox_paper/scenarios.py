"""The reference paper's four scenarios, as deterministic data generators.

The paper (section 4) evaluates on four data sets; this module rebuilds them:

============ ========= ========= =========================================================
scenario     beacons   ranges    source
============ ========= ========= =========================================================
scenario1    3         15        synthetic, short arc, noise-free (paper: 15)
scenario2    4         160       synthetic, rectangular loop, noise-free (paper: 160)
scenario3    6         6 654     synthetic indoor floor plan, ``none`` or ``noise1``
                                 (sigma 0.1 m); the paper's ROS/Gazebo log is not
                                 available, so this is a comparable stand-in
scenario4    4         3 529     the real CMU Plaza1 data (Djugash et al. 2009), bundled
                                 with sosbox-range, in three configurations
============ ========= ========= =========================================================

Scenario 4 configurations: ``none`` (the ground-truth distances ``true_range``
as ranges), ``noise1`` (``true_range`` plus zero-mean Gaussian noise with each
beacon's measured standard deviation of ``range - true_range``, 0.98-1.29 m)
and ``noise2`` (the raw measured ranges: that noise plus a bias of +2.6 to
+2.9 m; the paper prints the bias with the opposite sign, "-2.6 to -2.9 m", but
in the data ``range - true_range`` is positive).  Plaza1 has 3 529 ranges on
3 434 distinct poses; the paper counts the poses.

Synthetic robots measure in round-robin: pose ``k`` of the trajectory ranges
beacon ``k mod B`` (as a radio polling its beacons in turn).  Every generator
is deterministic: fixed geometry and, where there is noise, a fixed default
seed.  Noisy ranges are clipped at 0 (a range is a distance); with the
geometries below no clipping happens.

:func:`sosbox_paper.outliers.inject_outliers` replaces a fraction of the ranges of chosen beacons by
gross errors (the Figure 10 sweep).

A :class:`Scenario` holds the measurement columns of sosbox-range's CSV format
(``beacon_id``, ``robot_x``, ``robot_y``, optional ``robot_z``, ``range``, plus
``true_range``), the beacon truth, and the robot trajectory for figures.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import read_records
from sosbox_range.io.measurements import BeaconData, Dataset, Measurements, plaza1

__all__ = [
    "NOISE_LEVELS",
    "Scenario",
    "make_scenario",
    "plaza1_noise_std",
    "scenario1",
    "scenario2",
    "scenario3",
    "scenario4",
]

FloatArray = NDArray[np.float64]
Corners = tuple[tuple[float, ...], tuple[float, ...]]
_AXES = ("x", "y", "z")

#: Scenario name -> the noise configurations it supports.
NOISE_LEVELS: dict[str, tuple[str, ...]] = {
    "scenario1": ("none",),
    "scenario2": ("none",),
    "scenario3": ("none", "noise1"),
    "scenario4": ("none", "noise1", "noise2"),
}


@dataclass(frozen=True)
class Scenario:
    """One data set: measurements in sosbox-range's CSV columns, beacon truth, trajectory.

    Attributes
    ----------
    name
        ``scenario1`` ... ``scenario4``.
    noise
        ``none``, ``noise1`` or ``noise2``.
    beacon_id
        ``(N,)`` beacon ids (strings) of the measurements.
    robot
        ``(N, d)`` robot positions at the measurements.
    range
        ``(N,)`` ranges given to the estimators.
    true_range
        ``(N,)`` distances from ``robot`` to the true beacon.
    truth
        Beacon id -> true position, in the order the beacons are reported.
    trajectory
        ``(K, d)`` robot path, for figures.
    search_box
        ``(lo, hi)`` of the mapped area: the large initial box the paper's
        search starts from (its Table areas are this box's area over powers
        of 2).  Contains every beacon.
    outlier
        ``(N,)`` True where :func:`~sosbox_paper.outliers.inject_outliers` replaced the range.
    description
        One paragraph on where the data comes from.
    """

    name: str
    noise: str
    beacon_id: NDArray[np.str_]
    robot: FloatArray
    range: FloatArray
    true_range: FloatArray
    truth: dict[str, tuple[float, ...]]
    trajectory: FloatArray
    search_box: Corners | None = None
    outlier: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    description: str = ""

    def __post_init__(self) -> None:
        n = self.range.shape[0]
        if self.outlier.shape[0] == 0 and n:
            object.__setattr__(self, "outlier", np.zeros(n, dtype=bool))
        shapes = {
            "beacon_id": self.beacon_id.shape,
            "robot": self.robot.shape[:1],
            "true_range": self.true_range.shape,
            "outlier": self.outlier.shape,
        }
        bad = [k for k, s in shapes.items() if s != (n,)]
        if bad:
            raise ValueError(f"scenario {self.name}: {bad[0]} does not have {n} rows")

    @property
    def dim(self) -> int:
        """Number of coordinates (2 or 3)."""
        return int(self.robot.shape[1])

    @property
    def ids(self) -> list[str]:
        """Beacon ids, in the order of ``truth``."""
        return list(self.truth)

    @property
    def n_measurements(self) -> int:
        """Total number of ranges."""
        return int(self.range.shape[0])

    @property
    def label(self) -> str:
        """``scenario3/noise1`` style label."""
        return f"{self.name}/{self.noise}"

    def counts(self) -> dict[str, int]:
        """Beacon id -> number of ranges."""
        return {b: int(np.sum(self.beacon_id == b)) for b in self.ids}

    def beacon(self, beacon_id: str) -> tuple[FloatArray, FloatArray]:
        """``(positions (n, d), ranges (n,))`` of one beacon."""
        mask = self.beacon_id == str(beacon_id)
        if not mask.any():
            raise KeyError(beacon_id)
        return self.robot[mask], self.range[mask]

    def columns(self) -> dict[str, NDArray[Any]]:
        """The measurement CSV columns, name -> ``(N,)`` array, in file order."""
        cols: dict[str, NDArray[Any]] = {"beacon_id": self.beacon_id}
        for j in range(self.dim):
            cols[f"robot_{_AXES[j]}"] = self.robot[:, j]
        cols["range"] = self.range
        cols["true_range"] = self.true_range
        return cols

    def with_ranges(
        self, ranges: FloatArray, noise: str, outlier: NDArray[np.bool_] | None = None
    ) -> Scenario:
        """A copy with other ranges (same geometry and truth)."""
        r = np.asarray(ranges, dtype=np.float64)
        mask = np.zeros(r.shape[0], dtype=bool) if outlier is None else outlier
        return replace(self, range=r, noise=noise, outlier=mask)

    def to_measurements(self) -> Measurements:
        """The ranges as sosbox-range's :class:`~sosbox_range.io.measurements.Measurements`."""
        beacons = tuple(BeaconData(b, *self.beacon(b)) for b in self.ids)
        return Measurements(self.label, self.dim, beacons)

    def write_csv(self, path: str | Path) -> Path:
        """Write the measurement CSV (beacon_id, robot_x, robot_y[, robot_z], range, true_range).

        Floats are written with ``repr`` (round-trip exact).
        """
        cols = self.columns()
        p = Path(path)
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for row in zip(*(c.tolist() for c in cols.values()), strict=True):
                w.writerow([v if isinstance(v, str) else repr(float(v)) for v in row])
        return p

    def write_truth_csv(self, path: str | Path) -> Path:
        """Write the beacon truth CSV (``beacon_id, x, y[, z]``)."""
        p = Path(path)
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["beacon_id", *_AXES[: self.dim]])
            for b, xyz in self.truth.items():
                w.writerow([b, *(repr(float(v)) for v in xyz)])
        return p

    def write_trajectory_csv(self, path: str | Path) -> Path:
        """Write the trajectory CSV (``x, y[, z]``)."""
        p = Path(path)
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(_AXES[: self.dim])
            w.writerows([[repr(float(v)) for v in row] for row in self.trajectory.tolist()])
        return p


# --------------------------------------------------------------------------- helpers


def _polyline(waypoints: Sequence[Sequence[float]], n: int) -> FloatArray:
    """``n`` points equally spaced by arc length along the polyline through ``waypoints``.

    With cumulative arc length ``s`` at the waypoints (``s_0 = 0``, total ``L``),
    point ``k`` is the polyline at ``s = k L / (n - 1)``, interpolated linearly
    per coordinate (first and last points are the end waypoints).
    """
    w = np.asarray(waypoints, dtype=np.float64)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(w, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, w[:, j]) for j in range(w.shape[1])])


def _round_robin(
    name: str,
    noise: str,
    poses: FloatArray,
    beacons: dict[str, tuple[float, ...]],
    trajectory: FloatArray,
    search_box: Corners,
    description: str,
) -> Scenario:
    """Noise-free scenario where pose ``k`` ranges beacon ``k mod B``."""
    ids = list(beacons)
    which = np.arange(poses.shape[0]) % len(ids)
    pos = np.asarray([beacons[b] for b in ids], dtype=np.float64)[which]
    true = np.linalg.norm(poses - pos, axis=1)
    bid = np.asarray(ids)[which].astype(np.str_)
    return Scenario(
        name, noise, bid, poses.copy(), true.copy(), true, dict(beacons), trajectory,
        search_box, description=description,
    )  # fmt: skip


def _gaussian(scn: Scenario, sigma: FloatArray, seed: int, noise: str) -> Scenario:
    """``scn`` with ranges ``max(true_range + sigma * N(0, 1), 0)`` (one draw per range)."""
    z = np.random.default_rng(seed).standard_normal(scn.n_measurements)
    return scn.with_ranges(np.maximum(scn.true_range + sigma * z, 0.0), noise)


def _check_noise(name: str, noise: str) -> None:
    if noise not in NOISE_LEVELS[name]:
        valid = ", ".join(NOISE_LEVELS[name])
        raise ValueError(f"{name} has no noise configuration {noise!r}; choose from {valid}")


# --------------------------------------------------------------------------- scenarios 1-3

#: Scenario 1 beacons: B1 far from the short arc (its five circles are nearly
#: concentric, so the explored set is a ring until late), B2 beside the arc
#: (its mirror image across the chord stays nearly consistent: the search
#: follows two symmetric modes), B3 behind the start of the arc.
SCENARIO1_BEACONS: dict[str, tuple[float, ...]] = {
    "1": (13.0, 9.5),
    "2": (6.3, 3.4),
    "3": (-1.8, -2.9),
}

#: Scenario 2 beacons around and inside a 12 m x 8 m loop.
SCENARIO2_BEACONS: dict[str, tuple[float, ...]] = {
    "1": (-3.2, -2.7),
    "2": (15.4, 1.3),
    "3": (9.1, 11.6),
    "4": (4.3, 4.1),
}

#: Scenario 3 beacons in a 30 m x 20 m floor plan (on walls and in rooms).
SCENARIO3_BEACONS: dict[str, tuple[float, ...]] = {
    "1": (1.3, 1.1),
    "2": (28.6, 1.4),
    "3": (15.2, 9.7),
    "4": (1.6, 18.7),
    "5": (28.4, 18.3),
    "6": (21.7, 13.2),
}

#: Scenario 3 robot waypoints: corridors along y = 4 and y = 16 joined by
#: a central corridor x = 15, with visits into six rooms (doorways at x = 5,
#: 10, 20, 25), closing the loop at the start.
SCENARIO3_WAYPOINTS: tuple[tuple[float, float], ...] = (
    (2.0, 4.0), (5.0, 4.0), (5.0, 1.8), (7.5, 1.8), (5.0, 4.0), (10.0, 4.0), (10.0, 7.5),
    (12.0, 7.5), (10.0, 4.0), (15.0, 4.0), (20.0, 4.0), (20.0, 1.8), (23.0, 1.8),
    (20.0, 4.0), (25.0, 4.0), (25.0, 7.0), (27.5, 7.0), (25.0, 4.0), (28.0, 4.0),
    (28.0, 10.0), (15.0, 10.0), (15.0, 4.0), (15.0, 16.0), (20.0, 16.0), (20.0, 12.5),
    (23.5, 12.5), (20.0, 16.0), (25.0, 16.0), (25.0, 18.5), (27.0, 18.5), (25.0, 16.0),
    (15.0, 16.0), (10.0, 16.0), (10.0, 12.5), (7.0, 12.5), (10.0, 16.0), (5.0, 16.0),
    (5.0, 18.5), (3.0, 18.5), (5.0, 16.0), (2.0, 16.0), (2.0, 10.0), (2.0, 4.0),
)  # fmt: skip


def scenario1() -> Scenario:
    """Scenario 1: 3 beacons, 15 noise-free ranges from a short arc.

    Geometry: 15 poses equally spaced in ``t`` on the arc
    ``(4 t, 0.6 sin(pi t))``, ``t in [0, 1]`` (4 m long, 0.6 m bulge); pose
    ``k`` ranges beacon ``k mod 3`` (5 ranges per beacon); beacons
    :data:`SCENARIO1_BEACONS`; search box ``[-5, 15]^2``.  So few ranges from
    so short a path make B1's explored set ring-shaped and B2 two-mode (the
    paper's Figure 1).
    """
    t = np.linspace(0.0, 1.0, 15)
    poses = np.column_stack([4.0 * t, 0.6 * np.sin(np.pi * t)])
    tt = np.linspace(0.0, 1.0, 101)
    path = np.column_stack([4.0 * tt, 0.6 * np.sin(np.pi * tt)])
    return _round_robin(
        "scenario1", "none", poses, SCENARIO1_BEACONS, path, ((-5.0, -5.0), (15.0, 15.0)),
        "Synthetic: 15 noise-free ranges to 3 beacons from a 4 m arc (paper: 15 ranges).",
    )  # fmt: skip


def scenario2() -> Scenario:
    """Scenario 2: 4 beacons, 160 noise-free ranges from a rectangular loop.

    Geometry: 160 poses equally spaced by arc length on the closed rectangle
    ``(0, 0) -> (12, 0) -> (12, 8) -> (0, 8) -> (0, 0)`` (40 m); pose ``k``
    ranges beacon ``k mod 4`` (40 per beacon); beacons
    :data:`SCENARIO2_BEACONS` (three outside the loop, one inside); search box
    ``[-6, 18] x [-6, 14]``.
    """
    corners = [(0.0, 0.0), (12.0, 0.0), (12.0, 8.0), (0.0, 8.0), (0.0, 0.0)]
    poses = _polyline(corners, 160)
    return _round_robin(
        "scenario2", "none", poses, SCENARIO2_BEACONS, np.asarray(corners),
        ((-6.0, -6.0), (18.0, 14.0)),
        "Synthetic: 160 noise-free ranges to 4 beacons from a 12 m x 8 m loop (paper: 160).",
    )  # fmt: skip


def scenario3(noise: str = "none", *, sigma: float = 0.1, seed: int = 3) -> Scenario:
    """Scenario 3: 6 beacons, 6 654 ranges along an indoor-like path.

    The paper's data comes from a ROS/Gazebo simulation that is not
    available; this is a comparable stand-in with the same counts.  Geometry:
    a 30 m x 20 m floor plan, the robot following
    :data:`SCENARIO3_WAYPOINTS` (corridors and six room visits, about 182 m),
    6 654 poses equally spaced by arc length, pose ``k`` ranging beacon
    ``k mod 6`` (1 109 per beacon), beacons :data:`SCENARIO3_BEACONS`, search
    box the floor plan ``[0, 30] x [0, 20]``.

    Parameters
    ----------
    noise
        ``"none"`` or ``"noise1"``: ``range = true_range + sigma * N(0, 1)``
        (zero-mean white Gaussian), clipped at 0.
    sigma
        Noise 1 standard deviation in metres (paper: 0.1).
    seed
        Seed of the Noise 1 draw.
    """
    _check_noise("scenario3", noise)
    poses = _polyline(SCENARIO3_WAYPOINTS, 6654)
    scn = _round_robin(
        "scenario3", "none", poses, SCENARIO3_BEACONS, np.asarray(SCENARIO3_WAYPOINTS),
        ((0.0, 0.0), (30.0, 20.0)),
        "Synthetic indoor stand-in for the paper's ROS/Gazebo data set (not available): "
        "6 654 ranges to 6 beacons in a 30 m x 20 m floor plan.",
    )  # fmt: skip
    if noise == "noise1":
        return _gaussian(scn, np.full(scn.n_measurements, float(sigma)), seed, "noise1")
    return scn


# --------------------------------------------------------------------------- scenario 4


def _read_csv(path: Path) -> dict[str, list[str]]:
    """Column name -> values of a CSV file with a header row (empty rows skipped)."""
    records = read_records(path)
    header = [h.strip() for h in records[0][1]]
    body = [row for _, row in records[1:] if row]
    return {h: [r[j].strip() for r in body] for j, h in enumerate(header)}


def plaza1_noise_std(
    ranges: FloatArray, true_range: FloatArray, beacon_id: NDArray[np.str_]
) -> dict[str, float]:
    """Per-beacon sample standard deviation (``ddof=1``) of ``range - true_range``."""
    err = ranges - true_range
    return {
        str(b): float(np.std(err[beacon_id == b], ddof=1))
        for b in dict.fromkeys(beacon_id.tolist())
    }


def scenario4(
    noise: str = "none", *, seed: int = 4, data_dir: str | Path | None = None
) -> Scenario:
    """Scenario 4: the real Plaza1 data (4 beacons, 3 529 ranges), three configurations.

    Read from the copy bundled with sosbox-range
    (:func:`sosbox_range.io.measurements.plaza1`): robot
    positions are the ground-truth path interpolated at the range times,
    ``true_range`` the distance to the surveyed beacon.  Search box the
    90 m x 90 m square ``[-60, 30] x [-20, 70]`` around path and beacons.

    Parameters
    ----------
    noise
        ``"none"``: ``range = true_range``; ``"noise1"``:
        ``range = true_range + s_b N(0, 1)`` with ``s_b`` beacon b's measured
        standard deviation of ``range - true_range`` (:func:`plaza1_noise_std`:
        1.00 / 1.29 / 1.27 / 0.98 m), clipped at 0; ``"noise2"``: the raw
        measured ranges (bias +2.6 to +2.9 m, scale-like).
    seed
        Seed of the Noise 1 draw.
    data_dir
        Another directory with Plaza1-format ``ranges.csv``, ``beacons.csv``
        and ``trajectory.csv`` (default: the bundled copy).
    """
    _check_noise("scenario4", noise)
    files = plaza1()
    if data_dir is not None:
        root = Path(data_dir)
        files = Dataset(
            "plaza1", root / "ranges.csv", root / "beacons.csv", root / "trajectory.csv"
        )
    r = _read_csv(files.ranges)
    b = _read_csv(files.beacons)
    tr = _read_csv(files.trajectory)
    bid = np.asarray(r["beacon_id"]).astype(np.str_)
    robot = np.column_stack([np.asarray(r["robot_x"], float), np.asarray(r["robot_y"], float)])
    measured = np.asarray(r["range"], dtype=np.float64)
    true = np.asarray(r["true_range"], dtype=np.float64)
    truth: dict[str, tuple[float, ...]] = {
        k: (float(x), float(y)) for k, x, y in zip(b["beacon_id"], b["x"], b["y"], strict=True)
    }
    path = np.column_stack([np.asarray(tr["x"], float), np.asarray(tr["y"], float)])
    scn = Scenario(
        "scenario4", "none", bid, robot, true.copy(), true, truth, path,
        ((-60.0, -20.0), (30.0, 70.0)),
        description="Real: CMU Plaza1 (Djugash, Hamner, Singh 2009), 3 529 ranges to 4 beacons "
        "(3 434 distinct poses, the paper's count).",
    )  # fmt: skip
    if noise == "noise1":
        std = plaza1_noise_std(measured, true, bid)
        sigma = np.asarray([std[k] for k in bid.tolist()])
        return _gaussian(scn, sigma, seed, "noise1")
    if noise == "noise2":
        return scn.with_ranges(measured, "noise2")
    return scn


def make_scenario(name: str, noise: str = "none") -> Scenario:
    """The scenario ``name`` (``scenario1`` ... ``scenario4``) with ``noise``, default seeds."""
    if name not in NOISE_LEVELS:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(NOISE_LEVELS)}")
    _check_noise(name, noise)
    if name == "scenario1":
        return scenario1()
    if name == "scenario2":
        return scenario2()
    if name == "scenario3":
        return scenario3(noise)
    return scenario4(noise)
