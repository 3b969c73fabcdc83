"""Closed-form decisions for separable constraints.

If ``p(u) = c + sum_j (a_j u_j^2 + b_j u_j)`` (no cross terms), then ``p > 0`` on
``[-1, 1]^n`` is certified iff ``m = c + sum_j min_{|t| <= 1} q_j(t) > 0`` with
``q_j(t) = a_j t^2 + b_j t``: the S-lemma with one constraint per coordinate is
lossless.  The optimal multiplier of ``1 - u_j^2`` is ``q_j'(t*) / g_j'(t*)``::

    interior minimiser (a_j > 0, |b_j| < 2 a_j):  min q_j = -b_j^2 / (4 a_j),  sigma_j* = 0
    otherwise (t* = -sign(b_j)):  min q_j = a_j - |b_j|,  sigma_j* = (|b_j| - 2 a_j) / 2

The emitted certificate spends a quarter of ``m`` on ``eps`` and a quarter on
``delta = m / (4 n)`` added to every ``sigma_j``, which keeps ``G`` positive
definite (its Schur complement on the last entry is at least ``m / 2``).

Problems of very small or very large magnitude are rescaled by an exact power
of two first (``b_j^2`` would underflow or overflow), and the multipliers
scaled back: the verdict does not depend on the units of the data.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.backends.options import validate_options
from sosbox.core.box import FloatArray
from sosbox.core.decisions import Decisions, Status
from sosbox.core.template import FamilyTemplate
from sosbox.errors import ConfigError

__all__ = ["SeparableBackend", "closed_form_minimum", "make_separable"]


def closed_form_minimum(problems: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Exact ``min p`` over ``[-1, 1]^n`` and the optimal multipliers, per problem."""
    n = problems.shape[-1] - 1
    idx = np.arange(n)
    a = problems[:, idx, idx]
    b = 2.0 * problems[:, idx, n]
    c = problems[:, n, n]
    abs_b = np.abs(b)
    interior = (a > 0.0) & (abs_b < 2.0 * a)
    safe_a = np.where(interior, a, 1.0)
    coord_min = np.where(interior, -(b * b) / (4.0 * safe_a), a - abs_b)
    sigma = np.where(interior, 0.0, 0.5 * (abs_b - 2.0 * a))
    return c + coord_min.sum(axis=-1), sigma


#: Problems whose largest entry lies outside ``[2^-LIMIT, 2^LIMIT]`` are rescaled.
_SCALE_LIMIT = 256


def _power_of_two_scale(problems: FloatArray) -> NDArray[np.int64] | None:
    """Per-problem exponents ``e`` with ``2^-e P`` of order one, or None if none is needed.

    The usual batch is decided by two cheap bounds: its largest entry, and the
    constant terms ``P[n, n]``, each a lower bound on its problem's largest
    entry.  Only otherwise is every problem's largest entry computed.
    """
    n = problems.shape[-1] - 1
    constant = np.abs(problems[:, n, n])
    if float(constant.min()) > 2.0**-_SCALE_LIMIT and float(np.abs(problems).max()) < (
        2.0**_SCALE_LIMIT
    ):
        return None
    peak = np.abs(problems).max(axis=(1, 2))
    if np.all((peak == 0.0) | ((peak > 2.0**-_SCALE_LIMIT) & (peak < 2.0**_SCALE_LIMIT))):
        return None
    _, exponent = np.frexp(np.where(np.isfinite(peak) & (peak > 0.0), peak, 1.0))
    return np.asarray(exponent, dtype=np.int64)


class SeparableBackend:
    """Exact verdicts and closed-form certificates, vectorised over the batch."""

    name = "separable"

    def decide(self, problems: FloatArray) -> Decisions:
        """See :class:`~sosbox.backends.base.Backend`."""
        K = problems.shape[0]
        n = problems.shape[-1] - 1
        exponent = _power_of_two_scale(problems) if K else None
        if exponent is not None:
            problems = np.ldexp(problems, -exponent[:, None, None])
        minimum, sigma_opt = closed_form_minimum(problems)
        certified = minimum > 0.0
        status = np.where(certified, np.int8(Status.INCONSISTENT), np.int8(Status.NO_CERTIFICATE))
        slack = np.where(certified, minimum, 0.0)
        sigma = np.where(certified[:, None], sigma_opt + (slack / (4.0 * n))[:, None], 0.0)
        eps = 0.25 * slack
        if exponent is not None:
            sigma, eps = np.ldexp(sigma, exponent[:, None]), np.ldexp(eps, exponent)
        return Decisions(status=status.astype(np.int8).reshape(K), sigma=sigma, eps=eps)


def make_separable(family: FamilyTemplate, options: Mapping[str, Any]) -> SeparableBackend:
    """Factory of the ``separable`` backend (refuses non-separable families)."""
    validate_options("separable", (), options)
    if not family.separable:
        raise ConfigError(
            f"backend 'separable' needs a separable family; {family.name!r} has cross terms "
            "(use 'auto', 'clarabel', 'scs' or 'cvxpy')"
        )
    return SeparableBackend()
