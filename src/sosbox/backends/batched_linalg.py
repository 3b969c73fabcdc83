"""Small dense linear algebra on ``(m, m, K)`` arrays, vectorised over the batch ``K``.

The helpers of :mod:`sosbox.backends.batched`: every operation is written out
entry by entry, so each numpy call works on all ``K`` problems at once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray

__all__ = ["add_d", "certificate_ok", "cholesky", "cholesky_solve", "inverse_from_cholesky"]

BoolArray = NDArray[np.bool_]


def cholesky(S: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Lower Cholesky factors of ``S[:, :, k]`` and where every pivot is > 0."""
    m = S.shape[0]
    L = np.zeros_like(S)
    ok = np.ones(S.shape[-1], dtype=bool)
    for j in range(m):
        d = S[j, j] - np.square(L[j, :j]).sum(axis=0) if j else S[j, j].copy()
        ok &= d > 0.0
        ljj = np.sqrt(np.where(ok, d, 1.0))
        L[j, j] = ljj
        if j + 1 < m:
            rows = S[j + 1 :, j]
            if j:
                rows = rows - (L[j + 1 :, :j] * L[j, :j][None]).sum(axis=1)
            L[j + 1 :, j] = rows / ljj
    return L, ok


def inverse_from_cholesky(L: FloatArray) -> FloatArray:
    """``S^{-1} = L^{-T} L^{-1}`` from the lower factor ``L``."""
    m = L.shape[0]
    V = np.zeros_like(L)
    for i in range(m):
        inv = 1.0 / L[i, i]
        V[i, i] = inv
        if i:
            V[i, :i] = -(L[i, :i][:, None] * V[:i, :i]).sum(axis=0) * inv
    W = np.empty_like(L)
    for a in range(m):
        W[a, a:] = (V[a:, a][:, None] * V[a:, a:]).sum(axis=0)
        W[a + 1 :, a] = W[a, a + 1 :]
    return W


def cholesky_solve(L: FloatArray, g: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``x = S^{-1} g`` and ``y = L^{-1} g`` (so ``g^T S^{-1} g = |y|^2``)."""
    m = L.shape[0]
    y = np.empty_like(g)
    for i in range(m):
        acc = g[i] - (L[i, :i] * y[:i]).sum(axis=0) if i else g[i]
        y[i] = acc / L[i, i]
    x = np.empty_like(g)
    for i in reversed(range(m)):
        acc = y[i] - (L[i + 1 :, i] * x[i + 1 :]).sum(axis=0) if i + 1 < m else y[i]
        x[i] = acc / L[i, i]
    return x, y


def add_d(Q: FloatArray, sigma: FloatArray, shift: FloatArray) -> FloatArray:
    """``Q + diag(sigma, -sum(sigma)) - shift * I``."""
    n = sigma.shape[0]
    S = Q.copy()
    idx = np.arange(n)
    S[idx, idx] += sigma - shift
    S[n, n] -= sigma.sum(axis=0) + shift
    return S


def certificate_ok(Q: FloatArray, sigma: FloatArray, eps: FloatArray, margin: float) -> BoolArray:
    """Cholesky test of ``Q + diag(sigma, -eps - sum(sigma)) - margin I`` (scaled units)."""
    n = sigma.shape[0]
    G = add_d(Q, sigma, np.full(Q.shape[-1], margin))
    G[n, n] -= eps
    finite = np.isfinite(sigma).all(axis=0) & np.isfinite(eps) & (sigma >= 0.0).all(axis=0)
    _, ok = cholesky(np.where(finite, G, -1.0))
    return np.asarray(ok & finite & (eps > 0.0), dtype=bool)
