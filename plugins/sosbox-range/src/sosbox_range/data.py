"""Reading and validating range-only data (formats: docs/range-mapping.md).

Measurement CSV: a header row with ``beacon_id``, ``robot_x``, ``robot_y``,
optional ``robot_z`` and ``range``; other columns are ignored.  Truth CSV:
``beacon_id``, ``x``, ``y``, optional ``z``.  Trajectory CSV (for figures):
``x``, ``y``, optional ``z`` (``t`` and others ignored).

Every problem raises :class:`sosbox.errors.DataError` with one line naming the
file and the line (the header is line 1).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError, parse_number, read_table

__all__ = [
    "BeaconData",
    "Dataset",
    "Measurements",
    "bundled_dataset",
    "load_measurements",
    "load_trajectory",
    "load_truth",
    "plaza1",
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
    """All range measurements of a file, grouped by beacon (in order of first appearance)."""

    source: str
    dim: int
    beacons: tuple[BeaconData, ...]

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
        return Measurements(self.source, self.dim, tuple(self.beacon(str(i)) for i in ids))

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
    if text == "":
        raise DataError(f"{path}, line {line}: {column} is empty")
    value = parse_number(path, line, column, text)
    if abs(value) > MAX_ABS_VALUE:
        raise DataError(
            f"{path}, line {line}: {column} {text} is too large (the search squares distances "
            f"in double precision; |values| up to {MAX_ABS_VALUE:g}): use larger units"
        )
    return value


def load_measurements(path: str | Path) -> Measurements:
    """Read a measurement CSV: 2D without a ``robot_z`` column, 3D with one.

    Raises
    ------
    DataError
        Unreadable or empty file, missing column, empty beacon id, a value that
        is not a finite number, a negative range, a row without ``robot_z`` in a
        3D file, or a file without measurements.
    """
    p = Path(path)
    header, rows = _rows(p, ("beacon_id", "robot_x", "robot_y", "range"))
    dim = 3 if "robot_z" in header else 2
    coords = [f"robot_{a}" for a in _AXES[:dim]]
    groups: dict[str, tuple[list[list[float]], list[float]]] = {}
    for line, row in rows:
        beacon = row["beacon_id"]
        if beacon == "":
            raise DataError(f"{p}, line {line}: beacon_id is empty")
        if dim == 3 and row["robot_z"] == "":
            raise DataError(
                f"{p}, line {line}: robot_z is empty; mixed 2D and 3D rows "
                "(a file with a robot_z column needs it on every row)"
            )
        pos = [_number(p, line, c, row[c]) for c in coords]
        r = _number(p, line, "range", row["range"])
        if r < 0:
            raise DataError(f"{p}, line {line}: range {r:g} is negative")
        positions, ranges = groups.setdefault(beacon, ([], []))
        positions.append(pos)
        ranges.append(r)
    if not groups:
        raise DataError(f"{p}: no measurements (only a header row)")
    beacons = tuple(
        BeaconData(b, np.asarray(pos, dtype=np.float64), np.asarray(r, dtype=np.float64))
        for b, (pos, r) in groups.items()
    )
    return Measurements(str(p), dim, beacons)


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
