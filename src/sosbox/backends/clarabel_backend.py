"""Clarabel through its Python API, one solver object reused for every problem.

Only the right-hand side ``b = svec(P)`` changes between problems, so the
solver is built once and updated with ``solver.update(b=...)``.  Any status
other than ``Solved`` is undecided.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sosbox.backends.lmi import LmiBackend, conic_matrix, svec_indices, svec_scale
from sosbox.backends.options import OptionSpec, validate_options
from sosbox.core.box import FloatArray
from sosbox.core.suggest import unknown_name
from sosbox.core.template import FamilyTemplate
from sosbox.errors import BackendError, ConfigError

__all__ = ["OPTIONS", "PASSTHROUGH", "ClarabelBackend", "check_options", "make_clarabel"]

#: The Clarabel settings sosbox sets itself; every other key goes to Clarabel.
OPTIONS = (
    OptionSpec("verbose", bool, False, "print Clarabel's iterations"),
    OptionSpec("max_iter", int, 100, "interior-point iterations per problem", 0),
    OptionSpec("time_limit", float, 5.0, "seconds per problem"),
    OptionSpec(
        "chordal_decomposition_enable",
        bool,
        False,
        "keep off: it forbids the data updates, so the solver is rebuilt per problem",
    ),
)
PASSTHROUGH = "any other attribute of clarabel.DefaultSettings, checked by Clarabel"


class ClarabelBackend(LmiBackend):
    """The normalised LMI solved by Clarabel (PSD cone: upper triangle, sqrt(2)-scaled)."""

    name = "clarabel"

    def __init__(self, n: int, options: Mapping[str, Any]) -> None:
        try:
            import clarabel
            import scipy.sparse as sp
        except ImportError as exc:
            raise BackendError(f"backend 'clarabel' needs the clarabel package: {exc}") from None
        self._clarabel = clarabel
        m = n + 1
        rows, cols = svec_indices(m, "upper")
        self._rows, self._cols = rows, cols
        self._scale = svec_scale(rows, cols)
        n_var = n + 1  # sigma_1..sigma_n, t
        self._A = sp.csc_matrix(conic_matrix(n, rows, cols))
        self._P = sp.csc_matrix((n_var, n_var))
        self._q = np.zeros(n_var)
        self._q[n] = -1.0
        self._cones = [clarabel.NonnegativeConeT(n), clarabel.PSDTriangleConeT(m)]
        self._settings = _settings(clarabel.DefaultSettings(), options)
        self._solver: Any = None
        super().__init__(n, options)

    def _rhs(self, P: FloatArray) -> FloatArray:
        b = np.zeros(self.n + len(self._rows))
        b[self.n :] = P[self._rows, self._cols] * self._scale
        return b

    def _solve(self, P_scaled: FloatArray) -> tuple[bool, FloatArray, float]:
        b = self._rhs(P_scaled)
        if self._solver is None or not self._solver.is_data_update_allowed():
            self._solver = self._clarabel.DefaultSolver(
                self._P, self._q, self._A, b, self._cones, self._settings
            )
        else:
            self._solver.update(b=b)
        sol = self._solver.solve()
        ok = sol.status == self._clarabel.SolverStatus.Solved
        x = np.asarray(sol.x, dtype=float)
        return ok, x[: self.n], float(x[self.n])


def _settings(settings: Any, options: Mapping[str, Any]) -> Any:
    """``settings`` with the validated options set (Clarabel checks the pass-through ones)."""
    values, extra = validate_options("clarabel", OPTIONS, options, passthrough=True)
    valid = sorted(
        key
        for key in dir(settings)
        if not key.startswith("_") and not callable(getattr(settings, key))
    )
    for key, value in {**values, **extra}.items():
        if key not in valid:
            head = f"backend 'clarabel': unknown option {key!r}"
            raise ConfigError(unknown_name(head, key, valid, f"valid options: {', '.join(valid)}"))
        try:
            setattr(settings, key, value)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ConfigError(f"backend 'clarabel': bad value for {key!r}: {exc}") from None
    return settings


def check_options(options: Mapping[str, Any]) -> None:
    """ConfigError for an option Clarabel would refuse (the declared ones only without clarabel)."""
    try:
        import clarabel
    except ImportError:
        validate_options("clarabel", OPTIONS, options, passthrough=True)
        return
    _settings(clarabel.DefaultSettings(), options)


def make_clarabel(family: FamilyTemplate, options: Mapping[str, Any]) -> ClarabelBackend:
    """Factory of the ``clarabel`` backend; options are Clarabel settings."""
    return ClarabelBackend(family.dim, options)
