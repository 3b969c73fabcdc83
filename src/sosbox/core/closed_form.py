"""Exact positivity of separable quadratics on the unit box, with their certificates.

If ``p(u) = c + sum_j (a_j u_j^2 + b_j u_j)`` (no cross terms), then ``p > 0`` on
``[-1, 1]^n`` is certified iff ``m = c + sum_j min_{|t| <= 1} q_j(t) > 0`` with
``q_j(t) = a_j t^2 + b_j t``: the S-lemma with one constraint per coordinate is
lossless.  The optimal multiplier of ``1 - u_j^2`` is ``q_j'(t*) / g_j'(t*)``::

    interior minimiser (a_j > 0, |b_j| < 2 a_j):  min q_j = -b_j^2 / (4 a_j),  sigma_j* = 0
    otherwise (t* = -sign(b_j)):  min q_j = a_j - |b_j|,  sigma_j* = (|b_j| - 2 a_j) / 2

The emitted certificate spends a quarter of ``m`` on ``eps`` and a quarter on
``delta = m / (4 n)`` added to every ``sigma_j``, which keeps the certificate's
Gram matrix positive definite (its Schur complement on the last entry is at
least ``m / 2``).  That matrix is an *arrowhead*: diagonal ``a_j + sigma_j``,
last column ``b_j / 2``, corner ``c - eps - sum sigma``
(:func:`~sosbox.core.certificate.verify_arrowhead` checks it).

Problems of very small or very large magnitude are rescaled by an exact power
of two first (``b_j^2`` would underflow or overflow) and the multipliers
scaled back, so the verdict does not depend on the units of the data.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray

__all__ = ["SCALE_LIMIT", "coordinate_minimum", "separable_certificates", "separable_signs"]

BoolArray = NDArray[np.bool_]

#: Problems whose largest coefficient lies outside ``[2^-LIMIT, 2^LIMIT]`` are rescaled.
SCALE_LIMIT = 256


def coordinate_minimum(
    a: FloatArray, b: FloatArray, c: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Exact ``min p`` over ``[-1, 1]^n`` and the optimal multipliers, per problem.

    Parameters
    ----------
    a, b
        ``(K, n)`` coefficients of ``u_j^2`` and ``u_j``.
    c
        ``(K,)`` constant terms.
    """
    abs_b = np.abs(b)
    interior = (a > 0.0) & (abs_b < 2.0 * a)
    safe_a = np.where(interior, a, 1.0)
    coord_min = np.where(interior, -(b * b) / (4.0 * safe_a), a - abs_b)
    sigma = np.where(interior, 0.0, 0.5 * (abs_b - 2.0 * a))
    return c + coord_min.sum(axis=-1), sigma


def separable_signs(
    a: FloatArray, half_b: FloatArray, c: FloatArray
) -> tuple[BoolArray, BoolArray]:
    """Where ``p`` is positive, and where it is negative, on all of ``[-1, 1]^n``.

    The verdicts of :func:`separable_certificates` for ``p`` and for ``-p``,
    from one pass: ``max_t q_j`` is ``-min_t (-q_j)``, evaluated with the
    same (sign-symmetric) floating-point operations, so ``negative`` is
    exactly ``separable_certificates(-a, -half_b, -c)[0]``.

    Parameters
    ----------
    a, half_b, c
        As :func:`separable_certificates`.
    """
    exponent = _exponents(a, half_b, c) if a.shape[0] else None
    if exponent is not None:
        a = np.ldexp(a, -exponent[:, None])
        half_b = np.ldexp(half_b, -exponent[:, None])
        c = np.ldexp(c, -exponent)
    b = 2.0 * half_b
    abs_b = np.abs(b)
    curved = abs_b < 2.0 * np.abs(a)  # the stationary point lies inside (a != 0)
    stationary = -(b * b) / (4.0 * np.where(curved, a, 1.0))
    low = np.where(curved & (a > 0.0), stationary, a - abs_b)
    high = np.where(curved & (a < 0.0), stationary, a + abs_b)
    return (
        np.asarray(c + low.sum(axis=-1) > 0.0, dtype=bool),
        np.asarray(c + high.sum(axis=-1) < 0.0, dtype=bool),
    )


def _exponents(a: FloatArray, half_b: FloatArray, c: FloatArray) -> NDArray[np.int64] | None:
    """Per-problem exponents ``e`` with ``2^-e p`` of order one, or None if none is needed.

    The usual batch is decided by two cheap bounds: its largest coefficient,
    and the constant terms, each a lower bound on its problem's largest
    coefficient.  Only otherwise is every problem's largest one computed.
    """
    lo, hi = 2.0**-SCALE_LIMIT, 2.0**SCALE_LIMIT
    peak_all = max(float(np.abs(a).max(initial=0.0)), float(np.abs(half_b).max(initial=0.0)))
    if float(np.abs(c).min()) > lo and max(peak_all, float(np.abs(c).max())) < hi:
        return None
    peak = np.maximum(np.abs(c), np.maximum(np.abs(a), np.abs(half_b)).max(axis=-1, initial=0.0))
    if np.all((peak == 0.0) | ((peak > lo) & (peak < hi))):
        return None
    _, exponent = np.frexp(np.where(np.isfinite(peak) & (peak > 0.0), peak, 1.0))
    return np.asarray(exponent, dtype=np.int64)


def separable_certificates(
    a: FloatArray, half_b: FloatArray, c: FloatArray
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """Which ``p = Q_u^T P Q_u`` are positive on ``[-1, 1]^n``, with certificates.

    Parameters
    ----------
    a, half_b, c
        The entries of the arrowhead Gram matrices ``P``: ``(K, n)`` diagonal
        ``P_jj``, ``(K, n)`` last column ``P_jn`` (half the coefficient of
        ``u_j``) and ``(K,)`` corner ``P_nn``.

    Returns
    -------
    certified, sigma, eps
        ``(K,)`` exact verdicts (``min p > 0``, up to the rounding of the
        closed form: verify before trusting one) and the multipliers of the
        module docstring (zero where not certified).
    """
    K, n = a.shape
    exponent = _exponents(a, half_b, c) if K else None
    if exponent is not None:
        a = np.ldexp(a, -exponent[:, None])
        half_b = np.ldexp(half_b, -exponent[:, None])
        c = np.ldexp(c, -exponent)
    minimum, sigma_opt = coordinate_minimum(a, 2.0 * half_b, c)
    certified = minimum > 0.0
    slack = np.where(certified, minimum, 0.0)
    sigma = np.where(certified[:, None], sigma_opt + (slack / (4.0 * n))[:, None], 0.0)
    eps = 0.25 * slack
    if exponent is not None:
        sigma, eps = np.ldexp(sigma, exponent[:, None]), np.ldexp(eps, exponent)
    return np.asarray(certified, dtype=bool), sigma, eps
