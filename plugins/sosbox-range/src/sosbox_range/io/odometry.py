"""Odometry logs for a motion bound: the distance travelled in each step, from three formats.

Step ``k >= 1`` runs from ``t[k-1]`` to ``t[k]`` and covers ``distance[k]``;
``distance[0]`` is the motion of the step that ended at ``t[0]`` (from an
unknown start, before the log's span) and never enters :meth:`Odometry.travelled`.

* ``csv``: a header with ``t``, ``distance``, optional ``delta_heading``
  (Plaza1's ``odometry.csv``: each row the distance and heading change since
  the previous row).
* ``gtsam``: the layout of GTSAM's examples/Data ``Plaza1_DR.txt``: rows
  ``t distance delta_heading`` separated by whitespace (GTSAM composes a
  step as "move ``distance`` along the current heading, then turn by
  ``delta_heading``").
* ``librsf``: ``odom2 t vx vy turn_rate ...`` lines, velocities in the
  robot's frame.  The line at ``t[k]`` describes the motion from the
  previous odom2 line's time ``t[k-1]`` to ``t[k]``: its distance is
  ``|(vx, vy)| * (t[k] - t[k-1])``, its heading change ``turn_rate * dt``.
  Evidence (M3500's ground truth, poses at t = 0, 1, ..., 3499; measured by
  benchmarks/odometry_bound_facts.py): the turn rate at ``k`` is within
  0.3 rad of the true heading change from ``k-1`` to ``k`` on all 3498 lines
  compared (median error 0.015 rad), but of the change from ``k`` to ``k+1``
  on only 53 %; and ``(vx, vy)`` is within 0.3 m/s of the true step
  ``p[k] - p[k-1]`` in the frame of pose ``k-1`` on all lines, in the frame
  of pose ``k`` on only 76 % (the libRSF/g2o step: move in the old frame,
  then turn).  The first odom2 line's step starts at the file's earliest
  time stamp (of its range2, odom2, point2 and angle lines; M3500: the
  ranges at t = 0), added as a row of distance 0; without an earlier time
  the first line only opens the log (distance 0).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError, parse_number
from sosbox_range.io.librsf import LIBRSF_FIELDS, detect_format, read_librsf, read_words
from sosbox_range.io.measurements import _read, seconds

__all__ = ["ODOMETRY_FORMATS", "Odometry", "read_odometry"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Odometry:
    """Distances travelled in consecutive steps.

    Attributes
    ----------
    t
        ``(m,)`` step end times in seconds, strictly increasing, ``m >= 2``.
    distance
        ``(m,)`` distance travelled during each step (``>= 0``); step ``k``
        runs from ``t[k-1]`` to ``t[k]`` (``distance[0]``: before ``t[0]``).
    heading_change
        ``(m,)`` heading change of each step in radians, or None.
    source
        The file read.
    """

    t: FloatArray
    distance: FloatArray
    heading_change: FloatArray | None
    source: str
    _cumulative: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.t.shape[0] < 2:
            raise DataError(f"{self.source}: {self.t.shape[0]} odometry row(s); a bound needs 2")
        cumulative = np.concatenate(([0.0], np.cumsum(self.distance[1:])))
        object.__setattr__(self, "_cumulative", cumulative)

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

    def _along(self, tau: FloatArray, snap: int) -> FloatArray:
        """Distance travelled from ``t[0]`` to ``tau``: linear inside a step, or whole steps.

        ``snap`` -1 rounds ``tau`` down to its step's start, +1 up to its end, 0 interpolates.
        """
        c = self._cumulative
        if snap == 0:
            return np.asarray(np.interp(tau, self.t, c), dtype=np.float64)
        if snap < 0:
            k = np.searchsorted(self.t, tau, side="right") - 1
        else:
            k = np.searchsorted(self.t, tau, side="left")
        k = np.clip(k, 0, len(self) - 1)
        return np.asarray(c[k], dtype=np.float64)

    def travelled_between(
        self,
        t0: Sequence[float] | FloatArray,
        t1: Sequence[float] | FloatArray,
        whole_steps: bool = False,
    ) -> FloatArray:
        """Distance travelled between each ``t0[i]`` and ``t1[i]`` (either order); NaN outside.

        Linear inside a step; with ``whole_steps`` every step the interval
        touches counts in full (an upper bound whatever the speed inside a step).
        """
        a, b = np.broadcast_arrays(np.asarray(t0, np.float64), np.asarray(t1, np.float64))
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        snap = 1 if whole_steps else 0
        out = self._along(hi, snap) - self._along(lo, -snap)
        return np.where(self.covers(lo) & self.covers(hi), np.maximum(out, 0.0), np.nan)

    def travelled(self, t0: float, t1: float, whole_steps: bool = False) -> float:
        """Distance travelled between ``t0`` and ``t1`` (see :meth:`travelled_between`).

        Raises
        ------
        DataError
            A time outside :attr:`span`.
        """
        d = float(self.travelled_between([t0], [t1], whole_steps)[0])
        if np.isnan(d):
            first, last = self.span
            raise DataError(
                f"{self.source}: t = {seconds(t0)} to {seconds(t1)} s is not within the "
                f"odometry's span ({seconds(first)} to {seconds(last)} s)"
            )
        return d


def _checked(
    path: Path, lines: list[int], t: FloatArray, distance: FloatArray, turn: FloatArray | None
) -> Odometry:
    """The odometry of these rows: times strictly increasing, distances ``>= 0``."""
    if t.shape[0] < 2:
        raise DataError(f"{path}: {t.shape[0]} odometry row(s); a motion bound needs at least 2")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise DataError(
            f"{path}, line {lines[k]}: t = {float(t[k])!r} does not increase "
            f"(the previous row has t = {float(t[k - 1])!r})"
        )
    negative = np.flatnonzero(distance < 0)
    if negative.size:
        k = int(negative[0])
        raise DataError(f"{path}, line {lines[k]}: distance {float(distance[k])!r} is negative")
    return Odometry(t, distance, turn, str(path))


def _csv_columns(header: list[str]) -> tuple[Sequence[str], str]:
    turn = ("delta_heading",) if "delta_heading" in header else ()
    return ("t", "distance", *turn), ""


def _read_csv(path: Path) -> Odometry:
    table = _read(path, _csv_columns)
    turn = table.numbers.get("delta_heading")
    return _checked(path, table.lines, table.numbers["t"], table.numbers["distance"], turn)


def _read_gtsam(path: Path) -> Odometry:
    lines: list[int] = []
    rows: list[list[float]] = []
    for line, words in read_words(path):
        if len(words) != 3:
            raise DataError(
                f"{path}, line {line}: {len(words)} fields, a GTSAM odometry row has 3 "
                "(t distance delta_heading)"
            )
        names = ("t", "distance", "delta_heading")
        rows.append([parse_number(path, line, n, w) for n, w in zip(names, words, strict=True)])
        lines.append(line)
    a = np.asarray(rows, dtype=np.float64)
    return _checked(path, lines, a[:, 0], a[:, 1], a[:, 2])


def _read_librsf(path: Path) -> Odometry:
    records = read_librsf(path, LIBRSF_FIELDS)
    odom = records["odom2"]
    if not len(odom):
        raise DataError(f"{path}: no odom2 lines (a libRSF odometry log has odom2 lines)")
    t, lines = odom.numbers["t"], list(odom.lines)
    speed = np.hypot(odom.numbers["vx"], odom.numbers["vy"])
    rate = odom.numbers["turn_rate"]
    start = min(float(r.numbers["t"].min()) for r in records.values() if len(r))
    if start < t[0]:  # the first step starts at the file's first time stamp
        t, speed, rate = (np.concatenate(([v], a)) for v, a in ((start, t), (0, speed), (0, rate)))
        lines = [lines[0], *lines]
    dt = np.concatenate(([0.0], np.diff(t)))
    return _checked(path, lines, t, speed * dt, rate * dt)


#: The readers by format name.
ODOMETRY_FORMATS: dict[str, Callable[[Path], Odometry]] = {
    "csv": _read_csv,
    "librsf": _read_librsf,
    "gtsam": _read_gtsam,
}
_DESCRIBED = {
    "csv": "a header with t,distance[,delta_heading]",
    "librsf": "odom2 lines",
    "gtsam": "3 numbers t distance delta_heading (Plaza1_DR.txt)",
}


def read_odometry(path: str | Path, input_format: str | None = None) -> Odometry:
    """Read an odometry log (``input_format`` one of :data:`ODOMETRY_FORMATS`; None detects it).

    Raises
    ------
    DataError
        An unknown or undetectable format, fewer than 2 rows, a time that does
        not increase, a negative distance, or a bad line (file and line named).
    """
    p = Path(path)
    name = input_format or detect_format(p, _DESCRIBED, gtsam_columns=3)
    reader = ODOMETRY_FORMATS.get(name)
    if reader is None:
        raise DataError(
            f"{p}: unknown odometry format {name!r} (formats: {', '.join(ODOMETRY_FORMATS)})"
        )
    return reader(p)
