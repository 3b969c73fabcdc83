"""Timed range logs for localization: ``(t, beacon_id, range)`` rows from three formats.

* ``csv``: a header with ``t``, ``beacon_id``, ``range`` (other columns
  ignored: Plaza1's ``ranges.csv`` reads as it is).
* ``librsf``: libRSF ``range2`` lines ``range2 t mean cov module_x module_y
  module_id`` (M3500); each module's position is collected into
  ``RangeLog.beacon_positions`` and must not change between lines.  A
  pseudorange is a noisy difference and may be negative (24 of M3500
  heavy-tailed's 28000): those lines are dropped and counted in
  ``RangeLog.dropped_negative`` (dropping a measurement never excludes the
  truth); the other formats refuse a negative range.
* ``gtsam``: the layout of GTSAM's examples/Data ``Plaza1_TD.txt``: rows
  ``t 0 beacon_id range`` separated by whitespace (the second column, the
  robot's id, is ignored).

:func:`read_range_log` detects the format from the first line when none is
given.  Rows are sorted by time (stable: equal times keep the file's order).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError, parse_number
from sosbox_range.io.librsf import detect_format, read_librsf, read_words
from sosbox_range.io.measurements import _read

__all__ = ["INPUT_FORMATS", "RangeLog", "read_range_log"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RangeLog:
    """Range measurements in time order.

    Attributes
    ----------
    t
        ``(n,)`` times in seconds, ascending.
    beacon_ids
        ``n`` beacon (module) ids as written in the file.
    ranges
        ``(n,)`` measured ranges, ``>= 0``.
    source
        The file read.
    beacon_positions
        Each beacon's position when the file gives it (libRSF), else None.
    dropped_negative
        Lines with a negative pseudorange left out (libRSF only).
    """

    t: FloatArray
    beacon_ids: tuple[str, ...]
    ranges: FloatArray
    source: str
    beacon_positions: dict[str, tuple[float, ...]] | None = None
    dropped_negative: int = 0

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def ids(self) -> list[str]:
        """The distinct beacon ids, in order of first appearance (in time)."""
        return list(dict.fromkeys(self.beacon_ids))


def _sorted(
    t: FloatArray,
    ids: list[str],
    ranges: FloatArray,
    source: Path,
    positions: dict[str, tuple[float, ...]] | None = None,
    dropped: int = 0,
) -> RangeLog:
    """The log of these rows sorted by time (stable)."""
    if not ids:
        raise DataError(f"{source}: no range measurements")
    order = np.argsort(t, kind="stable")
    ordered = tuple(ids[k] for k in order)
    return RangeLog(t[order], ordered, ranges[order], str(source), positions, dropped)


def _read_csv(path: Path) -> RangeLog:
    table = _read(path, ("t", "beacon_id", "range"))
    return _sorted(table.numbers["t"], table.texts["beacon_id"], table.numbers["range"], path)


def _read_gtsam(path: Path) -> RangeLog:
    t: list[float] = []
    ids: list[str] = []
    ranges: list[float] = []
    for line, words in read_words(path):
        if len(words) != 4:
            raise DataError(
                f"{path}, line {line}: {len(words)} fields, a GTSAM range row has 4 "
                "(t 0 beacon_id range)"
            )
        t.append(parse_number(path, line, "t", words[0]))
        ids.append(words[2])
        r = parse_number(path, line, "range", words[3])
        if r < 0:
            raise DataError(f"{path}, line {line}: range {words[3]} is negative")
        ranges.append(r)
    return _sorted(np.asarray(t), ids, np.asarray(ranges), path)


def _read_librsf(path: Path) -> RangeLog:
    rec = read_librsf(path, ("range2",))["range2"]
    if not len(rec):
        raise DataError(f"{path}: no range2 lines (a libRSF range log has range2 lines)")
    ids, x, y = rec.texts["id"], rec.numbers["x"], rec.numbers["y"]
    positions: dict[str, tuple[float, ...]] = {}
    first_line: dict[str, int] = {}
    for k, (module, line) in enumerate(zip(ids, rec.lines, strict=True)):
        p = (float(x[k]), float(y[k]))
        if module not in positions:
            positions[module], first_line[module] = p, line
        elif positions[module] != p:
            raise DataError(
                f"{path}, line {line}: module {module} is at {p[0]:g}, {p[1]:g}, "
                f"not at {positions[module][0]:g}, {positions[module][1]:g} "
                f"as on line {first_line[module]} (a beacon must not move)"
            )
    r = rec.numbers["range"]
    keep = r >= 0
    if not keep.any():
        raise DataError(f"{path}: every range2 pseudorange is negative")
    kept = [m for m, k in zip(ids, keep, strict=True) if k]
    return _sorted(
        rec.numbers["t"][keep],
        kept,
        r[keep],
        path,
        positions,
        int(np.count_nonzero(~keep)),
    )


#: The readers by format name.
INPUT_FORMATS: dict[str, Callable[[Path], RangeLog]] = {
    "csv": _read_csv,
    "librsf": _read_librsf,
    "gtsam": _read_gtsam,
}
_DESCRIBED = {
    "csv": "a header with t,beacon_id,range",
    "librsf": "range2 lines",
    "gtsam": "4 numbers t 0 beacon_id range (Plaza1_TD.txt)",
}


def read_range_log(path: str | Path, input_format: str | None = None) -> RangeLog:
    """Read a range log (``input_format`` one of :data:`INPUT_FORMATS`; None detects it).

    Raises
    ------
    DataError
        An unknown or undetectable format, or a bad line (its file and line named).
    """
    p = Path(path)
    name = input_format or detect_format(p, _DESCRIBED, gtsam_columns=4)
    reader = INPUT_FORMATS.get(name)
    if reader is None:
        raise DataError(
            f"{p}: unknown range log format {name!r} (formats: {', '.join(INPUT_FORMATS)})"
        )
    return reader(p)
