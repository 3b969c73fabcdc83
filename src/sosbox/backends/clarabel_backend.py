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
from sosbox.core.box import FloatArray
from sosbox.core.template import FamilyTemplate
from sosbox.errors import BackendError, ConfigError

__all__ = ["ClarabelBackend", "make_clarabel"]

# Chordal decomposition forbids data updates (and buys nothing on one tiny cone).
_DEFAULTS: dict[str, Any] = {
    "verbose": False,
    "max_iter": 100,
    "time_limit": 5.0,
    "chordal_decomposition_enable": False,
}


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
        settings = clarabel.DefaultSettings()
        for key, value in {**_DEFAULTS, **options}.items():
            if not hasattr(settings, key):
                raise ConfigError(f"backend 'clarabel': unknown option {key!r}")
            try:
                setattr(settings, key, value)
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"backend 'clarabel': bad value for {key!r}: {exc}") from None
        self._settings = settings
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


def make_clarabel(family: FamilyTemplate, options: Mapping[str, Any]) -> ClarabelBackend:
    """Factory of the ``clarabel`` backend; options are Clarabel settings."""
    return ClarabelBackend(family.dim, options)
