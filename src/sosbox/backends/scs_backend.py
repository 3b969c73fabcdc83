"""SCS through its Python API, one workspace reused via ``solver.update(b=...)``.

SCS's PSD cone packs the lower triangle column by column with sqrt(2)-scaled
off-diagonals; cones are ordered zero, nonnegative, ..., PSD.  Only status
``solved`` counts (``solved/inaccurate`` is undecided).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sosbox.backends.lmi import LmiBackend, conic_matrix, svec_indices, svec_scale
from sosbox.backends.options import OptionSpec, validate_options
from sosbox.core.box import FloatArray
from sosbox.core.template import FamilyTemplate
from sosbox.errors import BackendError

__all__ = ["OPTIONS", "ScsBackend", "make_scs"]

#: SCS settings; SCS checks the values.  Default none: SCS's own default.
OPTIONS = (
    OptionSpec("verbose", bool, False, "print SCS's iterations"),
    OptionSpec("eps_abs", float, 1e-9, "absolute tolerance"),
    OptionSpec("eps_rel", float, 1e-9, "relative tolerance"),
    OptionSpec("eps_infeas", float, None, "infeasibility tolerance"),
    OptionSpec("max_iters", int, 20000, "iterations per problem"),
    OptionSpec("time_limit_secs", float, None, "seconds per problem"),
    OptionSpec("normalize", bool, None, "heuristic data rescaling"),
    OptionSpec("scale", float, None, "initial dual scale factor"),
    OptionSpec("adaptive_scale", bool, None, "update the scale factor"),
    OptionSpec("rho_x", float, None, "primal constraint scaling"),
    OptionSpec("alpha", float, None, "relaxation parameter"),
    OptionSpec("acceleration_lookback", int, None, "Anderson acceleration memory"),
    OptionSpec("acceleration_interval", int, None, "iterations between accelerations"),
    OptionSpec("use_indirect", bool, None, "indirect linear solver"),
    OptionSpec("warm_start", bool, None, "warm-start from the previous solution"),
)


class ScsBackend(LmiBackend):
    """The normalised LMI solved by SCS."""

    name = "scs"

    def __init__(self, n: int, options: Mapping[str, Any]) -> None:
        try:
            import scipy.sparse as sp
            import scs
        except ImportError as exc:
            raise BackendError(f"backend 'scs' needs the scs package: {exc}") from None
        values, _ = validate_options("scs", OPTIONS, options)
        self._scs = scs
        m = n + 1
        rows, cols = svec_indices(m, "lower")
        self._rows, self._cols = rows, cols
        self._scale = svec_scale(rows, cols)
        self._A = sp.csc_matrix(conic_matrix(n, rows, cols))
        self._c = np.zeros(n + 1)
        self._c[n] = -1.0
        self._cone = {"l": n, "s": [m]}
        self._settings = {key: value for key, value in values.items() if value is not None}
        self._solver: Any = None
        super().__init__(n, options)

    def _solve(self, P_scaled: FloatArray) -> tuple[bool, FloatArray, float]:
        b = np.zeros(self.n + len(self._rows))
        b[self.n :] = P_scaled[self._rows, self._cols] * self._scale
        if self._solver is None:
            data = {"A": self._A, "b": b, "c": self._c}
            self._solver = self._scs.SCS(data, self._cone, **self._settings)
        else:
            self._solver.update(b=b)
        sol = self._solver.solve()
        ok = sol["info"]["status"] == "solved"
        x = np.asarray(sol["x"], dtype=float)
        return ok, x[: self.n], float(x[self.n])


def make_scs(family: FamilyTemplate, options: Mapping[str, Any]) -> ScsBackend:
    """Factory of the ``scs`` backend; options are SCS settings."""
    return ScsBackend(family.dim, options)
