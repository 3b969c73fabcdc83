"""Any conic solver cvxpy has installed, chosen by name.

The problem is built once with a symmetric ``cvxpy.Parameter`` for ``P``
(disciplined parametrised programming), so each solve only re-canonicalises
data.  Option ``rebuild = true`` instead builds a new problem for every test:
the reference paper's architecture, kept for benchmarks.  Options:
``solver`` (default ``"CLARABEL"``), ``rebuild``, and any keyword of
``Problem.solve`` passed through.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sosbox.backends.lmi import LmiBackend
from sosbox.backends.options import OptionSpec, validate_options
from sosbox.core.box import FloatArray
from sosbox.core.template import FamilyTemplate
from sosbox.errors import BackendError, ConfigError

__all__ = ["OPTIONS", "PASSTHROUGH", "CvxpyBackend", "make_cvxpy"]

OPTIONS = (
    OptionSpec("solver", str, "CLARABEL", "an installed cvxpy solver (case-insensitive)"),
    OptionSpec("rebuild", bool, False, "build a new problem per test (for benchmarks)"),
)
PASSTHROUGH = "keywords of cvxpy's Problem.solve, checked by cvxpy"


class CvxpyBackend(LmiBackend):
    """The normalised LMI through cvxpy."""

    name = "cvxpy"

    def __init__(self, n: int, options: Mapping[str, Any]) -> None:
        try:
            import cvxpy as cp
        except ImportError as exc:
            raise BackendError(f"backend 'cvxpy' needs the cvxpy package: {exc}") from None
        self._cp = cp
        self.n = n
        values, extra = validate_options("cvxpy", OPTIONS, options, passthrough=True)
        self._solver_name = str(values["solver"]).upper()
        self._rebuild = bool(values["rebuild"])
        installed: list[str] = cp.installed_solvers()  # type: ignore[no-untyped-call]
        if self._solver_name not in installed:
            raise ConfigError(
                f"backend 'cvxpy': solver {self._solver_name!r} is not installed; "
                f"installed: {', '.join(installed)}"
            )
        self._solve_kwargs = extra
        m = n + 1
        self._basis = [
            np.outer(np.eye(m)[j], np.eye(m)[j]) - np.outer(np.eye(m)[n], np.eye(m)[n])
            for j in range(n)
        ]
        self._param = cp.Parameter((m, m), symmetric=True)
        self._problem, self._sigma, self._t = self._build(self._param)
        super().__init__(n, options)

    def _build(self, P: Any) -> tuple[Any, Any, Any]:
        cp = self._cp
        m = self.n + 1
        sigma = cp.Variable(self.n)
        t = cp.Variable()
        M = P - t * np.eye(m)
        for j in range(self.n):
            M = M + sigma[j] * self._basis[j]
        problem = cp.Problem(cp.Maximize(t), [M >> 0, sigma >= 0])
        return problem, sigma, t

    def _solve(self, P_scaled: FloatArray) -> tuple[bool, FloatArray, float]:
        cp = self._cp
        P_sym = 0.5 * (P_scaled + P_scaled.T)
        if self._rebuild:
            problem, sigma, t = self._build(P_sym)
        else:
            self._param.value = P_sym
            problem, sigma, t = self._problem, self._sigma, self._t
        try:
            problem.solve(solver=self._solver_name, **self._solve_kwargs)
        except cp.error.SolverError:
            return False, np.zeros(self.n), float("nan")
        except TypeError as exc:
            raise ConfigError(f"backend 'cvxpy': {exc}") from None
        ok = problem.status == cp.OPTIMAL
        if not ok or sigma.value is None or t.value is None:
            return False, np.zeros(self.n), float("nan")
        return True, np.asarray(sigma.value, dtype=float), float(t.value)


def make_cvxpy(family: FamilyTemplate, options: Mapping[str, Any]) -> CvxpyBackend:
    """Factory of the ``cvxpy`` backend."""
    return CvxpyBackend(family.dim, options)
