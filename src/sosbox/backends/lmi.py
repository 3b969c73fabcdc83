"""The box-normalised LMI shared by the SDP backends.

For a Gram matrix ``P`` (``m = n + 1``) the backends solve::

    maximise t  over sigma in R^n, t
    subject to  M(sigma, t) = P + sum_j sigma_j (e_j e_j^T - E) - t I  >= 0,   sigma >= 0,

with ``E = e_m e_m^T``.  ``t > 0`` gives the certificate ``(sigma, eps = t / 2)``:
``P + diag(sigma, -sigma_sum - t/2) = M + diag(t, ..., t, t/2) >= (t/2) I``.
``P`` is scaled by ``s = max |P_ij|`` before solving and the solution scaled
back, so that solver tolerances are relative to the data.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np

from sosbox.backends.base import BackendBase
from sosbox.core.box import FloatArray
from sosbox.core.decisions import Decisions, Status
from sosbox.errors import BackendError, ConfigError

__all__ = ["LmiBackend", "conic_matrix", "svec_indices", "svec_scale"]

SQRT2 = math.sqrt(2.0)
#: A solver that raises on this many problems before solving any is broken.
_BROKEN_AFTER = 8


def svec_indices(m: int, triangle: str) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the packed triangle, column by column.

    ``triangle="upper"`` is Clarabel's convention, ``"lower"`` is SCS's.
    """
    if triangle == "upper":
        pairs = [(i, j) for j in range(m) for i in range(j + 1)]
    elif triangle == "lower":
        pairs = [(i, j) for j in range(m) for i in range(j, m)]
    else:  # pragma: no cover - internal misuse
        raise ValueError(triangle)
    rows, cols = zip(*pairs, strict=True)
    return np.array(rows), np.array(cols)


def svec_scale(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The ``sqrt(2)`` scaling of off-diagonal entries in a packed triangle."""
    return np.where(rows == cols, 1.0, SQRT2)


def conic_matrix(n: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``A`` of the conic form ``A z + s = b``, ``s in R^n_+ x PSD``, ``z = (sigma, t)``.

    The first ``n`` rows give ``s = sigma >= 0``; the others give
    ``s = svec(M(sigma, t)) = svec(P) - A_psd z`` in the packed order ``rows, cols``
    (only diagonal entries depend on ``z``, so the sqrt(2) scaling does not enter).
    """
    m = n + 1
    A = np.zeros((n + len(rows), n + 1))
    A[np.arange(n), np.arange(n)] = -1.0
    diag = {int(r): n + k for k, (r, c) in enumerate(zip(rows, cols, strict=True)) if r == c}
    for j in range(n):
        A[diag[j], j] = -1.0  # +sigma_j at (j, j)
        A[diag[m - 1], j] = 1.0  # -sigma_j at (m, m)
    for i in range(m):
        A[diag[i], n] = 1.0  # -t I
    return A


class LmiBackend(BackendBase, ABC):
    """Loops over problems, scales them and turns solver answers into decisions.

    Subclasses solve one scaled problem with :meth:`_solve` and return
    ``(ok, sigma, t)`` where ``ok`` is False for any status other than an
    accurate optimum.
    """

    name = "lmi"
    #: Scaled optimum above which a certificate is proposed for verification.
    certify_threshold = 1e-9

    def __init__(self, n: int, options: Mapping[str, Any]) -> None:
        self.n = n
        self.m = n + 1
        self.options = dict(options)
        self.solver_errors = 0
        self.solves_succeeded = 0
        self._check_solver()

    @abstractmethod
    def _solve(self, P_scaled: FloatArray) -> tuple[bool, FloatArray, float]:
        """Solve one scaled problem."""

    def decide(self, problems: FloatArray) -> Decisions:
        """See :class:`~sosbox.backends.base.Backend`."""
        K = problems.shape[0]
        out = Decisions.empty(K, self.n)
        scales = np.abs(problems).reshape(K, -1).max(axis=1)
        for k in range(K):
            s = float(scales[k])
            if not s > 0.0 or not math.isfinite(s):
                continue
            try:
                ok, sigma, t = self._solve(problems[k] / s)
            except Exception as exc:  # a crash on one problem leaves it undecided
                self.solver_errors += 1
                if self.solves_succeeded == 0 and self.solver_errors >= _BROKEN_AFTER:
                    raise BackendError(
                        f"backend {self.name!r}: the solver raised on its first "
                        f"{self.solver_errors} problems: {exc}"
                    ) from None
                continue
            self.solves_succeeded += 1
            if not ok or not np.all(np.isfinite(sigma)) or not math.isfinite(t):
                continue
            if t > self.certify_threshold:
                out.status[k] = Status.INCONSISTENT
                out.sigma[k] = np.maximum(sigma, 0.0) * s
                out.eps[k] = 0.5 * t * s
            else:
                out.status[k] = Status.NO_CERTIFICATE
        return out

    def _check_solver(self) -> None:
        """Solve ``p = 1`` (optimum ``t = 1 / (n + 1)``): a broken solver fails loudly here."""
        P = np.zeros((self.m, self.m))
        P[-1, -1] = 1.0
        try:
            ok, _, t = self._solve(P)
        except ConfigError:
            raise
        except Exception as exc:
            raise BackendError(
                f"backend {self.name!r}: solver failed on a trivial problem: {exc}"
            ) from None
        expected = 1.0 / self.m
        if not ok or not abs(t - expected) < 1e-4:
            raise BackendError(
                f"backend {self.name!r}: solver gave a wrong answer on a trivial problem "
                f"(status ok={ok}, optimum {t!r}, expected {expected:g})"
            )
