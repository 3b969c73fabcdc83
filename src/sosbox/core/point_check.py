"""A family's constraints evaluated at a known point: which ones it violates, by how much.

Before searching, evaluate the family at an answer you know (a surveyed beacon,
a simulated truth): every measurement consistent with it must satisfy every
constraint there.  For constraint ``j`` with Gram matrix ``F_j(theta)`` in the
basis ``Q = (x_1, ..., x_n, 1)`` and measurement row ``theta_i``, the value is

    f_ij = Q^T F_j(theta_i) Q,

and its scale ``a_ij = |Q|^T A_j(theta_i) |Q|`` (``A_j`` the template's
``gram_abs``, the sum of the absolute values of the terms) bounds the terms of
``f_ij``.  With the relative tolerance ``tau``, an ``"eq"`` constraint holds when
``|f_ij| <= tau a_ij``, a ``"ge"`` constraint when ``f_ij >= -tau a_ij``; the
tolerance absorbs the rounding of the evaluation (about ``1e-15 a_ij``), not
measurement noise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray
from sosbox.errors import ConfigError

__all__ = ["DEFAULT_TOLERANCE", "PointCheck", "as_point", "constraint_names"]

#: Relative tolerance of :class:`PointCheck`: a million times the rounding of one evaluation.
DEFAULT_TOLERANCE = 1e-9

#: Measurement rows :meth:`PointCheck.__str__` lists (``table(None)``: all of them).
SHOWN_ROWS = 10


def as_point(unknowns: Any, variables: Sequence[str], family: str) -> FloatArray:
    """The point as a finite ``(n,)`` array, from values in variable order or by name.

    Raises
    ------
    ConfigError
        For a missing or unknown name, the wrong number of values, or a
        non-finite one.
    """
    if isinstance(unknowns, Mapping):
        given = {str(name): value for name, value in unknowns.items()}
        missing = [v for v in variables if v not in given]
        unknown = sorted(set(given) - set(variables))
        if missing or unknown:
            what = f"no value for {missing[0]!r}" if missing else f"unknown name {unknown[0]!r}"
            raise ConfigError(
                f"family {family!r}: the point has {what} (the unknowns are {', '.join(variables)})"
            )
        unknowns = [given[v] for v in variables]
    try:
        point = np.asarray(unknowns, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"family {family!r}: the point {unknowns!r} is not numbers") from None
    if point.shape != (len(variables),):
        raise ConfigError(
            f"family {family!r}: the point needs {len(variables)} values "
            f"({', '.join(variables)}), got shape {point.shape}"
        )
    if not np.isfinite(point).all():
        raise ConfigError(f"family {family!r}: the point has a non-finite value")
    return point


def constraint_names(names: Sequence[str] | None, count: int, family: str) -> tuple[str, ...]:
    """``names`` checked (one string per constraint), or ``"0"``, ``"1"``, ... when None."""
    if names is None:
        return tuple(str(j) for j in range(count))
    checked = tuple(names)
    if len(checked) != count or not all(isinstance(n, str) and n for n in checked):
        raise ConfigError(
            f"family {family!r}: names must be {count} non-empty strings, one per constraint"
        )
    return checked


@dataclass(frozen=True, eq=False)
class PointCheck:
    """Every constraint of a family at one point, for every measurement row.

    ``str()`` is a report: a summary line, then per listed row each constraint
    with its value and whether it holds (violated rows first).

    Attributes
    ----------
    family
        The family's name.
    variables, point
        The unknowns and their values ``x``.
    names, kinds
        Per constraint: its name and ``"eq"`` or ``"ge"``.
    values
        ``(N, k)``: ``f_ij``, constraint ``j`` at ``x`` for row ``i``.
    scales
        ``(N, k)``: ``a_ij``, the sum of the absolute values of its terms.
    tolerance
        The relative tolerance ``tau``.
    """

    family: str
    variables: tuple[str, ...]
    point: tuple[float, ...]
    names: tuple[str, ...]
    kinds: tuple[str, ...]
    values: FloatArray
    scales: FloatArray
    tolerance: float

    @property
    def holds(self) -> NDArray[np.bool_]:
        """``(N, k)``: ``|f| <= tau a`` (eq) or ``f >= -tau a`` (ge)."""
        slack = self.tolerance * self.scales
        eq = np.array([kind == "eq" for kind in self.kinds])
        return np.where(eq, np.abs(self.values) <= slack, self.values >= -slack)

    @property
    def violation(self) -> FloatArray:
        """``(N, k)``: how much each constraint fails by, ``|f|`` (eq) or ``-f`` (ge), else 0."""
        eq = np.array([kind == "eq" for kind in self.kinds])
        amount = np.where(eq, np.abs(self.values), -self.values)
        return np.where(self.holds, 0.0, amount)

    @property
    def ok(self) -> bool:
        """True when the point satisfies every constraint of every row."""
        return bool(self.holds.all())

    @property
    def violated(self) -> tuple[tuple[int, int], ...]:
        """``(row, constraint)`` of every violated constraint value, row by row."""
        return tuple((int(i), int(j)) for i, j in np.argwhere(~self.holds))

    @property
    def rows_violated(self) -> tuple[int, ...]:
        """The measurement rows with at least one violated constraint."""
        return tuple(int(i) for i in np.flatnonzero(~self.holds.all(axis=1)))

    def summary(self) -> str:
        """One line: the point, the rows, what is violated and the worst violation."""
        at = ", ".join(f"{v}={x:.6g}" for v, x in zip(self.variables, self.point, strict=True))
        rows = self.values.shape[0]
        head = f"{self.family} at {at}, {rows} measurement row{'s' * (rows != 1)}: "
        if self.ok:
            return head + "every constraint holds"
        bad, on = len(self.violated), len(self.rows_violated)
        i, j = np.unravel_index(int(np.argmax(self.violation)), self.violation.shape)
        return head + (
            f"{bad} of {self.values.size} constraint values violated, on {on} "
            f"row{'s' * (on != 1)}; worst: row {i}, constraint {self.names[j]}, "
            f"by {self.violation[i, j]:.4g}"
        )

    def table(self, max_rows: int | None = SHOWN_ROWS) -> str:
        """The report: :meth:`summary`, then up to ``max_rows`` rows (None: all)."""
        order = self.rows_violated or tuple(range(self.values.shape[0]))
        shown = order if max_rows is None else order[:max_rows]
        cells = [("row", "constraint", "kind", "value", "holds")]
        holds = self.holds
        for i in shown:
            for j, name in enumerate(self.names):
                value = f"{self.values[i, j]:.4g}"
                cells.append((str(i), name, self.kinds[j], value, "yes" if holds[i, j] else "NO"))
        widths = [max(len(row[c]) for row in cells) for c in range(len(cells[0]))]
        lines = [self.summary()]
        for row in cells:
            lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())
        left = len(order) - len(shown)
        if left:
            kind = "violated rows" if self.rows_violated else "rows"
            lines.append(f"... {left} more {kind} (table(None) lists them)")
        if self.rows_violated and len(self.rows_violated) < self.values.shape[0]:
            lines.append("(rows where every constraint holds are not listed)")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()

    def __repr__(self) -> str:
        rows, count = self.values.shape
        return (
            f"PointCheck({self.family!r}, {rows} rows x {count} constraints, "
            f"{len(self.violated)} violated)"
        )
