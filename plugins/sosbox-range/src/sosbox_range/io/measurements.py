"""Reading and validating range-only data (formats: docs/range-mapping.md).

Measurement CSV: a header row with ``beacon_id``, ``robot_x``, ``robot_y``,
optional ``robot_z`` and ``range``; other columns are ignored.  Without the
robot columns (``t``, ``beacon_id``, ``range``) the robot positions are
interpolated from a timed trajectory (:func:`interpolate_positions`).  Truth
CSV: ``beacon_id``, ``x``, ``y``, optional ``z``.  Trajectory CSV: ``x``,
``y``, optional ``z`` for figures (:func:`load_trajectory`), with a strictly
increasing ``t`` to interpolate (:func:`load_timed_trajectory`).

Every problem raises :class:`sosbox.errors.DataError` with one line naming the
file and the line (the header is line 1).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError, normal, parse_number, read_table

__all__ = [
    "BeaconData",
    "Dataset",
    "Measurements",
    "Trajectory",
    "bundled_dataset",
    "interpolate_positions",
    "load_measurements",
    "load_timed_trajectory",
    "load_trajectory",
    "load_truth",
    "plaza1",
    "seconds",
]

FloatArray = NDArray[np.float64]
_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class BeaconData:
    """The measurements of one beacon.

    Attributes
    ----------
    id
        Beacon id as written in the file.
    positions
        ``(N, n)`` robot positions.
    ranges
        ``(N,)`` measured ranges (>= 0).
    """

    id: str
    positions: FloatArray
    ranges: FloatArray

    @property
    def dim(self) -> int:
        """Number of coordinates (2 or 3)."""
        return int(self.positions.shape[1])

    def __len__(self) -> int:
        return int(self.ranges.shape[0])


@dataclass(frozen=True)
class Measurements:
    """All range measurements of a file, grouped by beacon (in order of first appearance).

    ``outside_span`` counts the ranges refused because their time lies
    outside the trajectory their robot positions were interpolated from
    (``span``, that trajectory's first and last time; None when the file has
    robot positions).
    """

    source: str
    dim: int
    beacons: tuple[BeaconData, ...]
    outside_span: int = 0
    span: tuple[float, float] | None = None

    @property
    def ids(self) -> list[str]:
        """Beacon ids in file order."""
        return [b.id for b in self.beacons]

    def beacon(self, beacon_id: str) -> BeaconData:
        """The measurements of ``beacon_id`` (DataError if it has none)."""
        for b in self.beacons:
            if b.id == str(beacon_id):
                return b
        raise DataError(
            f"{self.source}: beacon {beacon_id!r} has no measurements "
            f"(beacons in the file: {', '.join(self.ids)})"
        )

    def select(self, ids: Sequence[str] | None) -> Measurements:
        """Only the beacons ``ids`` (all when None), in the given order."""
        if ids is None:
            return self
        chosen = tuple(self.beacon(str(i)) for i in ids)
        return replace(self, beacons=chosen)

    @property
    def robot_positions(self) -> FloatArray:
        """Every robot position of the file, ``(N_total, n)``."""
        return np.concatenate([b.positions for b in self.beacons])

    @property
    def n_measurements(self) -> int:
        """Total number of range measurements."""
        return sum(len(b) for b in self.beacons)


def _rows(
    path: Path, required: Sequence[str]
) -> tuple[list[str], Iterator[tuple[int, dict[str, str]]]]:
    """The header and ``(line number, row)`` pairs of a CSV file, checked for columns.

    A row's line number is the line it starts on (a quoted field may span lines).
    """
    header, rows = read_table(path, required)
    return header, (
        (line, {h: v.strip() for h, v in zip(header, values, strict=True)}) for line, values in rows
    )


#: Largest coordinate, range or error bound accepted: squares and sums of
#: squares must stay far from the double-precision overflow at 1.8e308.
MAX_ABS_VALUE = 1e100


def _number(path: Path, line: int, column: str, text: str) -> float:
    """A coordinate, range or time: finite, normal (or 0) and at most :data:`MAX_ABS_VALUE`."""
    if text == "":
        raise DataError(f"{path}, line {line}: {column} is empty")
    value = parse_number(path, line, column, text)
    if abs(value) > MAX_ABS_VALUE:
        raise DataError(
            f"{path}, line {line}: {column} {text} is too large (the search squares distances "
            f"in double precision; |values| up to {MAX_ABS_VALUE:g}): use larger units"
        )
    return normal(value, f"{path}, line {line}: {column}", DataError)


def load_measurements(
    path: str | Path, trajectory: Trajectory | str | Path | None = None
) -> Measurements:
    """Read a measurement CSV: 2D without a ``robot_z`` column, 3D with one.

    A file without robot positions (columns ``t``, ``beacon_id``, ``range``)
    needs ``trajectory`` (a :class:`Trajectory` or the path of a timed
    trajectory CSV): each range's robot position is interpolated linearly at
    its time ``t`` (:func:`interpolate_positions`), and the dimension is the
    trajectory's.  Ranges outside the trajectory's time span are dropped and
    counted in ``Measurements.outside_span``.  A file with robot positions
    ignores ``trajectory``.

    Raises
    ------
    DataError
        Unreadable or empty file, missing column, empty beacon id, a value that
        is not a finite number, a negative range, a row without ``robot_z`` in a
        3D file, a file without measurements, or (interpolating) every range
        outside the trajectory's time span.
    """
    p = Path(path)
    header, rows = _rows(p, ())
    if trajectory is not None and not {"robot_x", "robot_y"} & set(header):
        traj = (
            trajectory if isinstance(trajectory, Trajectory) else load_timed_trajectory(trajectory)
        )
        return _interpolated(p, header, rows, traj)
    note = (
        ""
        if {"robot_x", "robot_y"} & set(header)
        else "a file without robot positions needs --trajectory; "
    )
    _require(p, header, ("beacon_id", "robot_x", "robot_y", "range"), note)
    dim = 3 if "robot_z" in header else 2
    coords = [f"robot_{a}" for a in _AXES[:dim]]
    groups: dict[str, tuple[list[list[float]], list[float]]] = {}
    for line, row in rows:
        beacon, r = _beacon_range(p, line, row)
        if dim == 3 and row["robot_z"] == "":
            raise DataError(
                f"{p}, line {line}: robot_z is empty; mixed 2D and 3D rows "
                "(a file with a robot_z column needs it on every row)"
            )
        pos = [_number(p, line, c, row[c]) for c in coords]
        positions, ranges = groups.setdefault(beacon, ([], []))
        positions.append(pos)
        ranges.append(r)
    if not groups:
        raise DataError(f"{p}: no measurements (only a header row)")
    return Measurements(str(p), dim, _grouped(groups))


def _require(path: Path, header: Sequence[str], required: Sequence[str], note: str = "") -> None:
    """Refuse a header without the ``required`` columns (named, with those found)."""
    missing = [c for c in required if c not in header]
    if missing:
        raise DataError(
            f"{path}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
            f"({note}found: {', '.join(header) or 'none'})"
        )


def _beacon_range(path: Path, line: int, row: dict[str, str]) -> tuple[str, float]:
    """The beacon id and the range of a row, checked."""
    beacon = row["beacon_id"]
    if beacon == "":
        raise DataError(f"{path}, line {line}: beacon_id is empty")
    r = _number(path, line, "range", row["range"])
    if r < 0:
        raise DataError(f"{path}, line {line}: range {r:g} is negative")
    return beacon, r


def _grouped(groups: dict[str, tuple[list[list[float]], list[float]]]) -> tuple[BeaconData, ...]:
    return tuple(
        BeaconData(b, np.asarray(pos, dtype=np.float64), np.asarray(r, dtype=np.float64))
        for b, (pos, r) in groups.items()
    )


def _interpolated(
    path: Path,
    header: Sequence[str],
    rows: Iterator[tuple[int, dict[str, str]]],
    trajectory: Trajectory,
) -> Measurements:
    """The measurements of a ``t,beacon_id,range`` file, positions from ``trajectory``."""
    _require(path, header, ("t", "beacon_id", "range"), "robot positions from --trajectory; ")
    read = [
        (line, *_beacon_range(path, line, row), _number(path, line, "t", row["t"]))
        for line, row in rows
    ]
    if not read:
        raise DataError(f"{path}: no measurements (only a header row)")
    times = np.array([t for *_, t in read], dtype=np.float64)
    positions, inside = interpolate_positions(trajectory, times)
    t0, t1 = trajectory.span
    if not inside.any():
        raise DataError(
            f"{path}: all {len(read)} ranges lie outside the time span of {trajectory.source} "
            f"(t = {seconds(t0)} to {seconds(t1)} s; ranges from t = {seconds(times.min())} "
            f"to {seconds(times.max())} s)"
        )
    groups: dict[str, tuple[list[list[float]], list[float]]] = {}
    for (_, beacon, r, _), pos, keep in zip(read, positions.tolist(), inside, strict=True):
        if keep:
            pos_list, ranges = groups.setdefault(beacon, ([], []))
            pos_list.append(pos)
            ranges.append(r)
    dropped = int(np.count_nonzero(~inside))
    return Measurements(str(path), trajectory.dim, _grouped(groups), dropped, (t0, t1))


def seconds(t: float) -> str:
    """A time for messages, to the millisecond without trailing zeros (Unix times stay readable)."""
    return f"{t:.3f}".rstrip("0").rstrip(".")


@dataclass(frozen=True)
class Trajectory:
    """A timed robot path: positions ``points[k]`` at strictly increasing times ``t[k]``.

    Attributes
    ----------
    t
        ``(K,)`` times in seconds, strictly increasing, ``K >= 2``.
    points
        ``(K, n)`` robot positions (``n`` = 2 or 3).
    source
        Where it was read from.
    """

    t: FloatArray
    points: FloatArray
    source: str = "trajectory"

    def __post_init__(self) -> None:
        t, points = np.asarray(self.t, dtype=np.float64), np.asarray(self.points, dtype=np.float64)
        if t.ndim != 1 or points.ndim != 2 or points.shape[0] != t.shape[0]:
            raise DataError(
                f"{self.source}: t must be (K,) and points (K, n), got {t.shape} and {points.shape}"
            )
        if points.shape[1] not in (2, 3):
            raise DataError(f"{self.source}: points have {points.shape[1]} coordinates, not 2 or 3")
        if t.shape[0] < 2:
            raise DataError(f"{self.source}: {t.shape[0]} point(s); interpolating needs at least 2")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(points))):
            raise DataError(f"{self.source}: times and positions must be finite")
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            k = int(bad[0])
            raise DataError(
                f"{self.source}: t is not strictly increasing (point {k + 2}: "
                f"t = {t[k + 1]!r} after {t[k]!r})"
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "points", points)

    @property
    def dim(self) -> int:
        """Number of coordinates (2 or 3)."""
        return int(self.points.shape[1])

    @property
    def span(self) -> tuple[float, float]:
        """The first and the last time."""
        return float(self.t[0]), float(self.t[-1])


def interpolate_positions(
    trajectory: Trajectory, times: Sequence[float] | FloatArray
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Robot positions at ``times``, linear between the trajectory's points.

    For ``t[k] <= tau <= t[k+1]`` the position is
    ``p[k] + (tau - t[k]) / (t[k+1] - t[k]) * (p[k+1] - p[k])`` (each axis by
    :func:`numpy.interp`); at a trajectory time it is that point exactly.

    Returns
    -------
    positions, inside
        ``(M, n)`` positions and the ``(M,)`` mask of the times within
        ``[t[0], t[-1]]``; positions outside the span are NaN (refuse them).
    """
    tau = np.asarray(times, dtype=np.float64).reshape(-1)
    inside = (tau >= trajectory.t[0]) & (tau <= trajectory.t[-1])
    positions = np.full((tau.shape[0], trajectory.dim), np.nan)
    for a in range(trajectory.dim):
        positions[inside, a] = np.interp(tau[inside], trajectory.t, trajectory.points[:, a])
    return positions, inside


def load_truth(path: str | Path, dim: int | None = None) -> dict[str, tuple[float, ...]]:
    """Read a beacon truth CSV (``beacon_id``, ``x``, ``y``, optional ``z``).

    ``dim`` (the measurements' dimension) makes a 2D truth file for 3D data,
    or the reverse, a DataError.
    """
    p = Path(path)
    header, rows = _rows(p, ("beacon_id", "x", "y"))
    file_dim = 3 if "z" in header else 2
    if dim is not None and dim == 3 and file_dim == 2:
        raise DataError(f"{p}: the measurements are 3D but the truth file has no z column")
    if dim is not None and dim == 2 and file_dim == 3:
        raise DataError(f"{p}: the measurements are 2D but the truth file has a z column")
    use = dim or file_dim
    out: dict[str, tuple[float, ...]] = {}
    for line, row in rows:
        beacon = row["beacon_id"]
        if beacon == "":
            raise DataError(f"{p}, line {line}: beacon_id is empty")
        if beacon in out:
            raise DataError(f"{p}, line {line}: beacon {beacon!r} is listed twice")
        out[beacon] = tuple(_number(p, line, a, row[a]) for a in _AXES[:use])
    if not out:
        raise DataError(f"{p}: no beacons (only a header row)")
    return out


def load_trajectory(path: str | Path) -> FloatArray:
    """Read a robot path CSV (``x``, ``y``, optional ``z``) as an ``(K, n)`` array."""
    p = Path(path)
    header, rows = _rows(p, ("x", "y"))
    axes = _AXES[: 3 if "z" in header else 2]
    points = [[_number(p, line, a, row[a]) for a in axes] for line, row in rows]
    if not points:
        raise DataError(f"{p}: no trajectory points (only a header row)")
    return np.asarray(points, dtype=np.float64)


def load_timed_trajectory(path: str | Path) -> Trajectory:
    """Read a trajectory CSV with times (``t``, ``x``, ``y``, optional ``z``) to interpolate.

    Raises
    ------
    DataError
        A missing ``t`` column, a value that is not a finite number, fewer
        than 2 points, or times that do not strictly increase (the line named).
    """
    p = Path(path)
    header, rows = _rows(p, ("t", "x", "y"))
    axes = _AXES[: 3 if "z" in header else 2]
    times: list[float] = []
    points: list[list[float]] = []
    for line, row in rows:
        t = _number(p, line, "t", row["t"])
        if times and t <= times[-1]:
            raise DataError(
                f"{p}, line {line}: t = {row['t']} does not increase (the previous point has "
                f"t = {times[-1]!r}); a trajectory to interpolate needs strictly increasing times"
            )
        times.append(t)
        points.append([_number(p, line, a, row[a]) for a in axes])
    if len(times) < 2:
        raise DataError(f"{p}: {len(times)} trajectory point(s); interpolating needs at least 2")
    return Trajectory(np.asarray(times), np.asarray(points), str(p))


@dataclass(frozen=True)
class Dataset:
    """Paths of a bundled data set."""

    name: str
    ranges: Path
    beacons: Path
    trajectory: Path


def bundled_dataset(name: str = "plaza1") -> Dataset:
    """The files of a data set shipped with the package (``plaza1``)."""
    root = Path(str(resources.files("sosbox_range") / "data" / name))
    if not (root / "ranges.csv").is_file():
        raise DataError(f"no bundled data set {name!r}; available: plaza1")
    return Dataset(name, root / "ranges.csv", root / "beacons.csv", root / "trajectory.csv")


def plaza1() -> Dataset:
    """The bundled Plaza1 data set (CMU, Djugash et al. 2009): 4 beacons, 3529 ranges."""
    return bundled_dataset("plaza1")
