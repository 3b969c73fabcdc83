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

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import partial
from importlib import resources
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError, read_table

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
    "match_truth",
    "plaza1",
    "seconds",
]

FloatArray = NDArray[np.float64]
_AXES = ("x", "y", "z")
#: Which columns a reader reads, given the header: ``(columns, note of a missing one)``.
Layout = Callable[[list[str]], tuple[Sequence[str], str]]
#: A check of a parsed field, ``check(value, text)``: a reason to refuse it, or None.
FieldCheck = Callable[[Any, str], "str | None"]


class _Table(Protocol):
    """What the readers use of :func:`~sosbox.plugin_api.read_table`'s table."""

    @property
    def header(self) -> list[str]: ...
    @property
    def lines(self) -> list[int]: ...
    @property
    def numbers(self) -> dict[str, FloatArray]: ...
    @property
    def texts(self) -> dict[str, list[str]]: ...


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


#: Largest coordinate, range or error bound accepted: squares and sums of
#: squares must stay far from the double-precision overflow at 1.8e308.
MAX_ABS_VALUE = 1e100

#: What an empty field of a column says.
_EMPTY = {
    c: "is empty" for c in ("beacon_id", "robot_x", "robot_y", "range", "t", "x", "y", "z")
} | {
    "robot_z": "is empty; mixed 2D and 3D rows (a file with a robot_z column needs it on every row)"
}
_TOO_LARGE = (
    " (the search squares distances in double precision; "
    f"|values| up to {MAX_ABS_VALUE:g}): use larger units"
)


def _read(
    path: Path, columns: Sequence[str] | Layout, checks: Mapping[str, FieldCheck] | None = None
) -> _Table:
    """The ``columns`` of a CSV file, every field checked as it is parsed.

    Beacon ids are text, every other column a number: no field empty, numbers
    finite, normal (or 0) and at most :data:`MAX_ABS_VALUE` in magnitude,
    ranges ``>= 0``, and ``checks``.
    """
    return read_table(
        path,
        columns,
        text=("beacon_id",),
        empty=_EMPTY,
        max_abs=MAX_ABS_VALUE,
        too_large=_TOO_LARGE,
        normal=True,
        checks={"range": _not_negative, **(checks or {})},
    )


def _not_negative(r: float, text: str) -> str | None:
    return f"range {r:g} is negative" if r < 0 else None


def _measurement_columns(timed: bool, header: list[str]) -> tuple[Sequence[str], str]:
    """The columns of a measurement file and the note of a missing one.

    Without robot positions, and with a trajectory (``timed``): ``t``,
    ``beacon_id``, ``range``; otherwise ``beacon_id``, ``robot_x``,
    ``robot_y``, ``range`` and ``robot_z`` if there is one.
    """
    positions = bool({"robot_x", "robot_y"} & set(header))
    if timed and not positions:
        return ("t", "beacon_id", "range"), "robot positions from --trajectory; "
    note = "" if positions else "a file without robot positions needs --trajectory; "
    z = ("robot_z",) if "robot_z" in header else ()
    return ("beacon_id", "robot_x", "robot_y", "range", *z), note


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
    table = _read(p, partial(_measurement_columns, trajectory is not None))
    if not table.lines:
        raise DataError(f"{p}: no measurements (only a header row)")
    ids, ranges = table.texts["beacon_id"], table.numbers["range"]
    if "t" in table.numbers:
        assert trajectory is not None
        traj = (
            trajectory if isinstance(trajectory, Trajectory) else load_timed_trajectory(trajectory)
        )
        return _interpolated(p, ids, ranges, table.numbers["t"], traj)
    coords = [table.numbers[c] for c in ("robot_x", "robot_y", "robot_z") if c in table.numbers]
    return Measurements(str(p), len(coords), _grouped(ids, np.column_stack(coords), ranges))


def _grouped(ids: list[str], positions: FloatArray, ranges: FloatArray) -> tuple[BeaconData, ...]:
    """The rows of each beacon, the beacons in order of first appearance."""
    column = np.asarray(ids, dtype=object)
    return tuple(
        BeaconData(b, positions[column == b], ranges[column == b]) for b in dict.fromkeys(ids)
    )


def _interpolated(
    path: Path, ids: list[str], ranges: FloatArray, times: FloatArray, trajectory: Trajectory
) -> Measurements:
    """The measurements of a ``t,beacon_id,range`` file, positions from ``trajectory``."""
    positions, inside = interpolate_positions(trajectory, times)
    t0, t1 = trajectory.span
    if not inside.any():
        raise DataError(
            f"{path}: all {len(ids)} ranges lie outside the time span of {trajectory.source} "
            f"(t = {seconds(t0)} to {seconds(t1)} s; ranges from t = {seconds(times.min())} "
            f"to {seconds(times.max())} s)"
        )
    kept = [b for b, keep in zip(ids, inside, strict=True) if keep]
    beacons = _grouped(kept, positions[inside], ranges[inside])
    dropped = int(np.count_nonzero(~inside))
    return Measurements(str(path), trajectory.dim, beacons, dropped, (t0, t1))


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
    table = _read(p, partial(_truth_columns, p, dim), {"beacon_id": _listed_once()})
    if not table.lines:
        raise DataError(f"{p}: no beacons (only a header row)")
    coords = np.column_stack([table.numbers[a] for a in _AXES if a in table.numbers])
    return dict(zip(table.texts["beacon_id"], map(tuple, coords.tolist()), strict=True))


def _truth_columns(path: Path, dim: int | None, header: list[str]) -> tuple[Sequence[str], str]:
    """``beacon_id`` and the axes of a truth file; a DataError if they are not ``dim``'s."""
    required = ("beacon_id", "x", "y")
    if not set(required) <= set(header):
        return required, ""  # read_table names the missing columns
    file_dim = 3 if "z" in header else 2
    if dim is not None and dim == 3 and file_dim == 2:
        raise DataError(f"{path}: the measurements are 3D but the truth file has no z column")
    if dim is not None and dim == 2 and file_dim == 3:
        raise DataError(f"{path}: the measurements are 2D but the truth file has a z column")
    return ("beacon_id", *_AXES[: dim or file_dim]), ""


def _listed_once() -> FieldCheck:
    """A check refusing a beacon id met before (in this file)."""
    seen: set[str] = set()

    def check(beacon: str, text: str) -> str | None:
        if beacon in seen:
            return f"beacon {beacon!r} is listed twice"
        seen.add(beacon)
        return None

    return check


def match_truth(
    data: Measurements, truth: Mapping[str, Sequence[float]] | None, selected: bool
) -> dict[str, tuple[float, ...] | None]:
    """The true position of each beacon of ``data`` (None without ``truth``), checked.

    Unless only some beacons were ``selected``, a truth beacon without
    measurements is refused; a measured beacon without a truth position, or
    one of another dimension, always is.
    """
    if truth is None:
        return {b.id: None for b in data.beacons}
    if not selected:
        extra = [k for k in truth if k not in data.ids]
        if extra:
            raise DataError(
                f"truth: beacon {extra[0]!r} has no measurements in {data.source} "
                f"(measured beacons: {', '.join(data.ids)})"
            )
    missing = [b for b in data.ids if b not in truth]
    if missing:
        raise DataError(f"truth: no position for beacon {missing[0]!r}")
    for k in data.ids:
        if len(truth[k]) != data.dim:
            raise DataError(
                f"truth: beacon {k!r} has {len(truth[k])} coordinates, the data is {data.dim}D"
            )
    return {b: tuple(float(v) for v in truth[b]) for b in data.ids}


def _z(header: list[str]) -> tuple[str, ...]:
    """``("z",)`` if the header has a column ``z``, else ``()``."""
    return ("z",) if "z" in header else ()


def _plain_axes(header: list[str]) -> tuple[Sequence[str], str]:
    return ("x", "y", *_z(header)), ""


def _timed_axes(header: list[str]) -> tuple[Sequence[str], str]:
    return ("t", "x", "y", *_z(header)), ""


def _points(table: _Table) -> FloatArray:
    """The ``(K, n)`` points of a trajectory table."""
    return np.column_stack([table.numbers[a] for a in _AXES if a in table.numbers])


def load_trajectory(path: str | Path) -> FloatArray:
    """Read a robot path CSV (``x``, ``y``, optional ``z``) as an ``(K, n)`` array."""
    p = Path(path)
    table = _read(p, _plain_axes)
    if not table.lines:
        raise DataError(f"{p}: no trajectory points (only a header row)")
    return _points(table)


def load_timed_trajectory(path: str | Path) -> Trajectory:
    """Read a trajectory CSV with times (``t``, ``x``, ``y``, optional ``z``) to interpolate.

    Raises
    ------
    DataError
        A missing ``t`` column, a value that is not a finite number, fewer
        than 2 points, or times that do not strictly increase (the line named).
    """
    p = Path(path)
    table = _read(p, _timed_axes, {"t": _increasing()})
    if len(table.lines) < 2:
        raise DataError(
            f"{p}: {len(table.lines)} trajectory point(s); interpolating needs at least 2"
        )
    return Trajectory(table.numbers["t"], _points(table), str(p))


def _increasing() -> FieldCheck:
    """A check refusing a time not after the previous one (in this file)."""
    previous: list[float] = []

    def check(t: float, text: str) -> str | None:
        if previous and t <= previous[-1]:
            return (
                f"t = {text} does not increase (the previous point has t = {previous[-1]!r}); "
                "a trajectory to interpolate needs strictly increasing times"
            )
        previous[:] = [t]
        return None

    return check


@dataclass(frozen=True)
class Dataset:
    """Paths of a bundled data set."""

    name: str
    ranges: Path
    beacons: Path
    trajectory: Path
    odometry: Path | None = None


def bundled_dataset(name: str = "plaza1") -> Dataset:
    """The files of a data set shipped with the package (``plaza1``)."""
    root = Path(str(resources.files("sosbox_range") / "data" / name))
    if not (root / "ranges.csv").is_file():
        raise DataError(f"no bundled data set {name!r}; available: plaza1")
    files = ("ranges.csv", "beacons.csv", "trajectory.csv", "odometry.csv")
    return Dataset(name, *(root / f for f in files))


def plaza1() -> Dataset:
    """The bundled Plaza1 data set (CMU, Djugash et al. 2009): 4 beacons, 3529 ranges."""
    return bundled_dataset("plaza1")
