"""Ground-truth robot paths (2D) to evaluate a localization against.

* ``csv``: a header with ``t``, ``x``, ``y``, optional ``heading`` (Plaza1's
  ``trajectory.csv``), times strictly increasing.
* ``librsf``: ``point2 t x y ...`` lines (M3500_GT.txt) and, when the file has
  them, ``angle t angle ...`` lines at the same times (the heading).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError
from sosbox_range.io.librsf import detect_format, read_librsf
from sosbox_range.io.measurements import _read

__all__ = ["PATH_FORMATS", "TruePath", "read_true_path"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TruePath:
    """A timed 2D path.

    Attributes
    ----------
    t
        ``(m,)`` times in seconds, strictly increasing, ``m >= 2``.
    xy
        ``(m, 2)`` positions.
    heading
        ``(m,)`` headings in radians, or None.
    source
        The file read.
    """

    t: FloatArray
    xy: FloatArray
    heading: FloatArray | None
    source: str

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def span(self) -> tuple[float, float]:
        """The first and the last time."""
        return float(self.t[0]), float(self.t[-1])

    def covers(self, times: Sequence[float] | FloatArray) -> NDArray[np.bool_]:
        """Whether each time lies within :attr:`span`."""
        tau = np.asarray(times, dtype=np.float64)
        inside: NDArray[np.bool_] = (tau >= self.t[0]) & (tau <= self.t[-1])
        return inside

    def at(self, times: Sequence[float] | FloatArray) -> FloatArray:
        """``(k, 2)`` positions at ``times``, linear between points, NaN outside :attr:`span`."""
        tau = np.asarray(times, dtype=np.float64).reshape(-1)
        out = np.column_stack([np.interp(tau, self.t, self.xy[:, a]) for a in (0, 1)])
        out[~self.covers(tau)] = np.nan
        return out


def _checked(
    path: Path, lines: list[int], t: FloatArray, xy: FloatArray, heading: FloatArray | None
) -> TruePath:
    if t.shape[0] < 2:
        raise DataError(f"{path}: {t.shape[0]} path point(s); a path needs at least 2")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise DataError(
            f"{path}, line {lines[k]}: t = {float(t[k])!r} does not increase "
            f"(the previous point has t = {float(t[k - 1])!r})"
        )
    return TruePath(t, xy, heading, str(path))


def _csv_columns(header: list[str]) -> tuple[Sequence[str], str]:
    return ("t", "x", "y", *(("heading",) if "heading" in header else ())), ""


def _read_csv(path: Path) -> TruePath:
    table = _read(path, _csv_columns)
    xy = np.column_stack([table.numbers["x"], table.numbers["y"]])
    return _checked(path, table.lines, table.numbers["t"], xy, table.numbers.get("heading"))


def _read_librsf(path: Path) -> TruePath:
    records = read_librsf(path, ("point2", "angle"))
    points, angles = records["point2"], records["angle"]
    if not len(points):
        raise DataError(f"{path}: no point2 lines (a libRSF path has point2 lines)")
    t = points.numbers["t"]
    xy = np.column_stack([points.numbers["x"], points.numbers["y"]])
    heading = None
    if len(angles):
        by_time = dict(
            zip(angles.numbers["t"].tolist(), angles.numbers["angle"].tolist(), strict=True)
        )
        missing = [k for k, tk in enumerate(t.tolist()) if tk not in by_time]
        if missing or len(by_time) != len(angles) or len(angles) != len(points):
            where = points.lines[missing[0]] if missing else angles.lines[0]
            raise DataError(
                f"{path}, line {where}: the angle lines must give one heading at each "
                f"point2 time ({len(angles)} angle lines, {len(points)} point2 lines)"
            )
        heading = np.asarray([by_time[tk] for tk in t.tolist()], dtype=np.float64)
    return _checked(path, points.lines, t, xy, heading)


#: The readers by format name.
PATH_FORMATS: dict[str, Callable[[Path], TruePath]] = {"csv": _read_csv, "librsf": _read_librsf}
_DESCRIBED = {"csv": "a header with t,x,y[,heading]", "librsf": "point2 lines"}


def read_true_path(path: str | Path, input_format: str | None = None) -> TruePath:
    """Read a true path (``input_format`` one of :data:`PATH_FORMATS`; None detects it).

    Raises
    ------
    DataError
        An unknown or undetectable format, fewer than 2 points, a time that
        does not increase, or a bad line (its file and line named).
    """
    p = Path(path)
    name = input_format or detect_format(p, _DESCRIBED, gtsam_columns=0)
    reader = PATH_FORMATS.get(name)
    if reader is None:
        raise DataError(f"{p}: unknown path format {name!r} (formats: {', '.join(PATH_FORMATS)})")
    return reader(p)
