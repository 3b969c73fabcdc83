"""Box normalisation: the congruence that maps a box to ``[-1, 1]^n``.

With ``x = c + h * u`` (``c`` the centre, ``h`` the half-widths) the basis
transforms as ``Q_x = T Q_u`` with ``T = [[diag(h), c], [0, 1]]``, so a Gram
matrix ``F`` in ``x`` becomes ``T^T F T`` in ``u``.  Membership functions become
constant: ``g_j(x) = (x_j - lo_j)(hi_j - x_j) = h_j^2 (1 - u_j^2)``, whose Gram
matrix in ``u`` is ``E - e_j e_j^T`` with ``E = e_{n+1} e_{n+1}^T``.  A
certificate that ``p > 0`` on the box is then ``sigma >= 0`` and ``eps > 0``
with::

    G = T^T P T + diag(sigma_1, ..., sigma_n, -eps - sum(sigma))  positive definite.
"""

from __future__ import annotations

import itertools
from functools import cache

import numpy as np

from sosbox.core.box import FloatArray

__all__ = [
    "certificate_gram",
    "congruence",
    "normalise",
    "sample_points",
    "sample_values",
    "transform_abs",
]


def _centre_halfwidth(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    return (lo + hi) * 0.5, (hi - lo) * 0.5


def normalise(F: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Gram matrices ``T^T F T`` of the constraints in box-normalised coordinates.

    Parameters
    ----------
    F
        ``(K, n+1, n+1)`` Gram matrices in the original coordinates.
    lo, hi
        ``(K, n)`` box corners, one box per Gram matrix.

    Returns
    -------
    ``(K, n+1, n+1)`` Gram matrices in ``u in [-1, 1]^n``.
    """
    c, h = _centre_halfwidth(lo, hi)
    return congruence(F, c, h)


def transform_abs(F_abs: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """``|T|^T F_abs |T|``: the magnitude that bounds the rounding error of :func:`normalise`."""
    c, h = _centre_halfwidth(lo, hi)
    return congruence(F_abs, np.abs(c), np.abs(h))


def congruence(F: FloatArray, c: FloatArray, h: FloatArray) -> FloatArray:
    """``T^T F T`` with ``T = [[diag(h), c], [0, 1]]``, for ``(K, n+1, n+1)`` batches."""
    n = c.shape[-1]
    A = F[:, :n, :n]
    b = F[:, :n, n]
    Ac_b = np.einsum("kij,kj->ki", A, c) + b
    out = np.empty_like(F)
    out[:, :n, :n] = A * h[:, :, None] * h[:, None, :]
    col = h * Ac_b
    out[:, :n, n] = col
    out[:, n, :n] = col
    out[:, n, n] = np.einsum("ki,ki->k", Ac_b + b, c) + F[:, n, n]
    return out


def certificate_gram(P_u: FloatArray, sigma: FloatArray, eps: FloatArray) -> FloatArray:
    """``G = P_u + diag(sigma, -eps - sum(sigma))`` for a batch of certificates."""
    n = sigma.shape[-1]
    G = P_u.copy()
    idx = np.arange(n)
    G[:, idx, idx] += sigma
    G[:, n, n] -= eps + sigma.sum(axis=-1)
    return G


@cache
def sample_points(n: int) -> FloatArray:
    """The ``2^n`` corners and the centre of ``[-1, 1]^n``, one point per row."""
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
    pts = np.vstack([np.zeros((1, n)), corners])
    pts.setflags(write=False)
    return pts


def sample_values(P_u: FloatArray) -> FloatArray:
    """Values of the quadratic forms ``Q_u^T P_u Q_u`` at :func:`sample_points`.

    Returns a ``(K, S)`` array; a sign change (or a zero) along a row proves that
    the constraint's polynomial has a zero in the box.
    """
    m = P_u.shape[-1]
    # Q_u^T P Q_u = <P, Q_u Q_u^T>: one matrix product against the sample outer products.
    # einsum, not matmul: multithreaded BLAS on this tall, thin product is ~10x slower.
    values = np.einsum("ki,is->ks", P_u.reshape(P_u.shape[0], m * m), _sample_outer(m - 1))
    return np.asarray(values, dtype=np.float64)


@cache
def _sample_outer(n: int) -> FloatArray:
    """``(n+1)^2 x S`` matrix whose column s is ``vec(Q_s Q_s^T)``, ``Q_s = (u_s, 1)``."""
    Q = np.hstack([sample_points(n), np.ones((len(sample_points(n)), 1))])
    outer = np.asarray(np.einsum("si,sj->ijs", Q, Q).reshape((n + 1) ** 2, -1), dtype=np.float64)
    outer.setflags(write=False)
    return outer
