"""SoS positivity certificates and their verification.

A certificate that ``p(x) = sign * f(x; theta)`` is strictly positive on a box
consists of multipliers ``sigma_j >= 0`` and ``eps > 0`` such that (in the
box-normalised coordinates of :mod:`sosbox.core.normal_form`)::

    G = T^T P T + diag(sigma, -eps - sum(sigma))  is positive definite,

which gives ``p - eps - sum_j sigma_j (1 - u_j^2) = Q_u^T G Q_u >= 0`` and hence
``p >= eps > 0`` on the box.  In the original coordinates the multipliers are
``sigma_j / h_j^2`` (``g_j = h_j^2 (1 - u_j^2)``).

Verification never trusts the solver: it rebuilds ``G`` from the measurement
parameters, the box and the multipliers and

* ``"margin"``: runs a Cholesky factorisation of ``G - alpha I`` where
  ``alpha`` bounds every rounding error made on the way (template evaluation,
  congruence, assembly, factorisation; standard ``gamma_k = k u / (1 - k u)``
  bounds as in Higham 2002 and Rump 2006), so success proves ``G`` (exact) is
  positive definite.  The bound holds at every scale: norms are taken after an
  exact power-of-two rescaling (no squares underflow), and the absolute error
  of gradual underflow (at most ``eta = 2^-1074`` per operation, amplified by
  the factors applied after it) is added to ``alpha``;
* ``"exact"``: redoes everything in rational arithmetic (``fractions.Fraction``)
  and checks the pivots of an exact LDL^T factorisation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray
from sosbox.core.normal_form import certificate_gram, normalise, transform_abs
from sosbox.core.template import GramTemplate
from sosbox.errors import ConfigError

VerifyMode = Literal["margin", "exact"]
BoolArray = NDArray[np.bool_]
UNIT_ROUNDOFF = 2.0**-53
#: Exponent of the smallest subnormal ``2^-1074``: the largest absolute error of
#: one operation whose result underflows, even for library functions (``pow``)
#: that round faithfully rather than correctly (additions are exact there).
SUBNORMAL_EXPONENT = -1074

__all__ = [
    "Arrowhead",
    "Certificate",
    "VerifyMode",
    "arrowhead_cholesky_succeeds",
    "cholesky_succeeds",
    "exact_positive_definite",
    "gamma",
    "term_amplification",
    "underflow_bound",
    "verify_arrowhead",
    "verify_batch",
    "verify_certificate",
]


def gamma(k: int) -> float:
    """The rounding constant ``gamma_k = k u / (1 - k u)``."""
    ku = k * UNIT_ROUNDOFF
    return ku / (1.0 - ku)


def cholesky_succeeds(G: FloatArray) -> BoolArray:
    """Vectorised Cholesky test: True where every pivot of ``G`` is > 0."""
    K, m, _ = G.shape
    L = np.zeros_like(G)
    ok = np.ones(K, dtype=bool)
    for j in range(m):
        d = G[:, j, j] - np.einsum("kl,kl->k", L[:, j, :j], L[:, j, :j])
        ok &= d > 0.0
        ljj = np.sqrt(np.where(ok, d, 1.0))
        L[:, j, j] = ljj
        if j + 1 < m:
            rows = G[:, j + 1 :, j] - np.einsum("kil,kl->ki", L[:, j + 1 :, :j], L[:, j, :j])
            L[:, j + 1 :, j] = rows / ljj[:, None]
    return ok


def _frobenius(M: FloatArray) -> FloatArray:
    """``||M_k||_F`` per matrix, without underflow or overflow of the squares.

    The plain sum of squares underflows to zero once every entry is below
    about 1e-154 (and overflows above 1e154); such matrices are divided by a
    power of two ``2^e`` near their largest entry first, which changes no
    significant bit.
    """
    norm = np.sqrt(np.einsum("kij,kij->k", M, M))
    unsafe = ~((norm > _SAFE_NORM_LO) & (norm < _SAFE_NORM_HI))
    if unsafe.any():
        Mu = M[unsafe]
        peak = np.abs(Mu).max(axis=(1, 2))
        _, exponent = np.frexp(np.where(peak > 0.0, peak, 1.0))
        scaled = np.ldexp(Mu, -exponent[:, None, None])
        norm[unsafe] = np.ldexp(np.sqrt(np.einsum("kij,kij->k", scaled, scaled)), exponent)
    return np.asarray(norm, dtype=np.float64)


_SAFE_NORM_LO, _SAFE_NORM_HI = 2.0**-450, 2.0**450


def _underflow_bound(
    constraint: GramTemplate, parameters: FloatArray, lo: FloatArray, hi: FloatArray
) -> float:
    """Bound on ``||G_computed - G_exact||_2`` from gradual underflow alone, for the batch.

    Each operation whose result underflows adds at most ``eta`` to it, which
    the operations after it multiply by at most:

    * in the template, the other factors of the term (coefficient times
      parameters): at most ``A = max gram_abs(max(1, |theta|))``;
    * in the congruence ``T^T F T``, two entries of ``|T|``: at most ``s^2``
      with ``s = 1 + n max(|lo|, |hi|)``;
    * assembly and the Cholesky factorisation add ``eta``-sized errors with no
      further amplification (Demmel 1984).

    Entrywise bounds become a spectral one by the factor ``m = n + 1``.  One
    bound serves the whole batch (maxima over it): it is far below the
    relative margin unless the Gram entries are themselves near ``2^-1000``.
    The count of ``eta`` units is rounded up to an integer before it is
    scaled by ``eta = 2^-1074``, so the scaling itself is exact.
    """
    amplification = _term_amplification(constraint, parameters)
    return underflow_bound(constraint.rounding_ops, amplification, lo, hi)


def underflow_bound(
    rounding_ops: int, amplification: float, lo: FloatArray, hi: FloatArray
) -> float:
    """:func:`_underflow_bound` from the template's term amplification ``A``.

    ``A`` bounds ``max gram_abs(max(1, |theta|))`` over the certificates'
    parameters (:func:`_term_amplification`); a bound over more parameters
    or more boxes (larger ``A``, ``|lo|``, ``|hi|``) is larger, and so still
    a bound: the count grows with each of them.
    """
    n = lo.shape[1]
    m = n + 1
    s = 1.0 + n * max(float(np.abs(lo).max()), float(np.abs(hi).max()))
    template = rounding_ops * amplification + 2 * m + 4
    units = m * (s * s * template + m + 1) + 4 * m * (m + 2)
    if not math.isfinite(units):
        return _scaled_count(m, s, template)
    return float(np.ldexp(np.ceil(units * (1.0 + 1e-6)), SUBNORMAL_EXPONENT))


def _scaled_count(m: int, s: float, template: float) -> float:
    """:func:`_underflow_bound`'s ``eta`` count when it overflows a double, in integers.

    Large data (coordinates above about 1e76) makes the count itself
    overflow although the bound, ``2^-1074`` times it, is tiny: the same
    count, with every factor rounded up to an integer, is exact in Python's
    integers, and its quotient by ``2^1074`` is rounded up to a double.
    """
    if not (math.isfinite(s) and math.isfinite(template)):
        return math.inf
    side, term = math.ceil(s), math.ceil(template)
    units = m * (side * side * term + m + 1) + 4 * m * (m + 2)
    try:
        bound = float(Fraction(units, 2**-SUBNORMAL_EXPONENT))
    except OverflowError:
        return math.inf
    return math.nextafter(bound, math.inf)


def term_amplification(constraint: GramTemplate, parameters: FloatArray) -> float:
    """Public name of :func:`_term_amplification`."""
    return _term_amplification(constraint, parameters)


def _term_amplification(constraint: GramTemplate, parameters: FloatArray) -> float:
    """An upper bound on ``max gram_abs(max(1, |theta|))`` over the batch.

    For polynomial entries of degree ``d <= rounding_ops`` and ``Theta =
    max(1, max |theta|)``, every term is at most ``|coefficient| Theta^d``, so
    ``gram_abs(max(1, |theta|)) <= Theta^rounding_ops gram_abs(1, ..., 1)``:
    one evaluation at a row of ones.  When that bound is not finite (and for
    non-polynomial entries) the template is evaluated at every row.
    """
    theta = float(np.abs(parameters).max())
    if constraint.exact_gram is not None and theta < 2.0**64:
        unit = _unit_term_sum(constraint, parameters.shape[1])
        return max(1.0, theta) ** constraint.rounding_ops * unit
    return float(constraint.gram_abs(np.maximum(1.0, np.abs(parameters))).max())


@lru_cache(maxsize=256)
def _unit_term_sum(constraint: GramTemplate, n_parameters: int) -> float:
    """``max gram_abs(1, ..., 1)``: the largest sum of absolute coefficients of an entry."""
    return float(constraint.gram_abs(np.ones((1, n_parameters))).max())


def _margin(
    G: FloatArray, M: FloatArray, sigma: FloatArray, eps: FloatArray, ops: int
) -> FloatArray:
    """Upper bound on ``||G_computed - G_exact||_2`` plus Cholesky's backward error.

    Relative rounding only (``|delta| <= u`` per operation); see
    :func:`_underflow_bound` for the absolute part.
    """
    diag_abs = np.abs(np.diagonal(G, axis1=1, axis2=2))
    return _margin_of(diag_abs, _frobenius(M), sigma, eps, ops)


def _margin_of(
    diag_abs: FloatArray, m_norm: FloatArray, sigma: FloatArray, eps: FloatArray, ops: int
) -> FloatArray:
    """:func:`_margin` from ``|diag G|`` (``(K, n+1)``) and ``||M||_F`` (``(K,)``)."""
    n = sigma.shape[-1]
    m = n + 1
    data = gamma(ops + 2 * n + 6) * m_norm
    assembly = gamma(n + 2) * (
        np.abs(eps) + np.abs(sigma).sum(axis=-1)
    ) + UNIT_ROUNDOFF * diag_abs.max(axis=-1)
    factorisation = gamma(m + 2) * diag_abs.sum(axis=-1)
    return np.asarray(2.0 * (data + assembly + factorisation), dtype=np.float64)


def _well_formed(sigma: FloatArray, eps: FloatArray) -> BoolArray:
    """Multipliers a certificate may have: every ``sigma_j`` finite and ``>= 0``, ``eps > 0``."""
    return np.asarray(
        np.all(np.isfinite(sigma), axis=-1)
        & np.isfinite(eps)
        & np.all(sigma >= 0.0, axis=-1)
        & (eps > 0.0),
        dtype=bool,
    )


def verify_batch(
    constraint: GramTemplate,
    parameters: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    sign: FloatArray,
    sigma: FloatArray,
    eps: FloatArray,
    mode: VerifyMode = "margin",
    F: FloatArray | None = None,
    P_u: FloatArray | None = None,
) -> BoolArray:
    """Verify a batch of certificates for one constraint.

    Parameters
    ----------
    constraint
        The constraint's numeric template.
    parameters
        ``(K, p)`` measurement parameters, one row per certificate.
    lo, hi
        ``(K, n)`` boxes.
    sign
        ``(K,)`` +1 or -1: the certified polynomial is ``sign * f``.
    sigma, eps
        ``(K, n)`` and ``(K,)`` multipliers in normalised coordinates.
    mode
        ``"margin"`` (floating point with a proven rounding bound) or ``"exact"``.
    F
        Optional precomputed ``constraint.gram(parameters)``.
    P_u
        Optional precomputed ``normalise(F, lo, hi)`` (unsigned), the same
        floating-point computation this function would do.

    Returns
    -------
    ``(K,)`` booleans, True where the certificate proves positivity.
    """
    K = sign.shape[0]
    if K == 0:
        return np.zeros(0, dtype=bool)
    well_formed = _well_formed(sigma, eps) & ((sign == 1.0) | (sign == -1.0))
    if mode == "exact":
        if constraint.exact_gram is None:
            raise ConfigError(
                "verify = 'exact' needs constraint entries that are polynomials in the parameters"
            )
        exact = np.array(
            [
                bool(well_formed[k])
                and _verify_exact_one(
                    constraint, parameters[k], lo[k], hi[k], sign[k], sigma[k], eps[k]
                )
                for k in range(K)
            ],
            dtype=bool,
        )
        return np.asarray(exact, dtype=bool)
    if mode != "margin":
        raise ConfigError(f"unknown verify mode {mode!r}; choose 'margin' or 'exact'")
    if P_u is None:
        P_u = normalise(constraint.gram(parameters) if F is None else F, lo, hi)
    P_u = P_u * sign[:, None, None]
    # An overflow makes alpha or G infinite or NaN, which fails the Cholesky test.
    with np.errstate(over="ignore", invalid="ignore"):
        M = transform_abs(constraint.gram_abs(parameters), lo, hi)
        G = certificate_gram(
            P_u, np.where(well_formed[:, None], sigma, 0.0), np.where(well_formed, eps, 0.0)
        )
        alpha = _margin(G, M, sigma, eps, constraint.rounding_ops)
        alpha += 2.0 * _underflow_bound(constraint, parameters, lo, hi)
        idx = np.arange(G.shape[-1])
        G[:, idx, idx] -= alpha[:, None]
        return np.asarray(well_formed & cholesky_succeeds(G), dtype=bool)


@dataclass(frozen=True)
class Arrowhead:
    """Gram matrices without cross terms, by their entries.

    ``diag`` ``(K, n)``: ``G_jj``; ``col`` ``(K, n)``: ``G_jn = G_nj``;
    ``corner`` ``(K,)``: ``G_nn``; every other entry is zero.
    """

    diag: FloatArray
    col: FloatArray
    corner: FloatArray

    def frobenius(self) -> FloatArray:
        """``||G_k||_F`` per matrix (the off-diagonal entries count twice).

        Norms outside ``[2^-450, 2^450]`` are recomputed on the full matrices
        by :func:`_frobenius`, which rescales them exactly first.
        """
        norm = np.sqrt(
            np.einsum("kj,kj->k", self.diag, self.diag)
            + 2.0 * np.einsum("kj,kj->k", self.col, self.col)
            + self.corner * self.corner
        )
        unsafe = ~((norm > _SAFE_NORM_LO) & (norm < _SAFE_NORM_HI))
        if unsafe.any():
            norm[unsafe] = _frobenius(self.take(unsafe).full())
        return np.asarray(norm, dtype=np.float64)

    def take(self, rows: NDArray[np.bool_] | NDArray[np.int64]) -> Arrowhead:
        """The matrices ``rows``."""
        return Arrowhead(self.diag[rows], self.col[rows], self.corner[rows])

    def full(self) -> FloatArray:
        """The ``(K, n+1, n+1)`` matrices."""
        K, n = self.diag.shape
        G = np.zeros((K, n + 1, n + 1))
        idx = np.arange(n)
        G[:, idx, idx] = self.diag
        G[:, idx, n] = G[:, n, idx] = self.col
        G[:, n, n] = self.corner
        return G


def arrowhead_cholesky_succeeds(G: Arrowhead) -> BoolArray:
    """:func:`cholesky_succeeds` for arrowhead matrices, in ``O(n)`` per matrix.

    The Cholesky factor of an arrowhead matrix is an arrowhead too: pivots
    ``G_jj`` and ``s = G_nn - sum_j G_jn^2 / G_jj``.  These are the operations
    the general factorisation performs once its products with exact zeros
    (exact, and adding nothing) are left out, in the same order, so the
    verdict and its backward-error bound are those of the general one.
    """
    ok = np.all(G.diag > 0.0, axis=-1)
    ljj = np.sqrt(np.where(ok[:, None], G.diag, 1.0))
    last_row = G.col / ljj
    pivot = G.corner - np.einsum("kl,kl->k", last_row, last_row)
    return np.asarray(ok & (pivot > 0.0), dtype=bool)


def verify_arrowhead(
    constraint: GramTemplate,
    parameters: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    G: Arrowhead,
    M: Arrowhead,
    sigma: FloatArray,
    eps: FloatArray,
) -> BoolArray:
    """``"margin"`` verification of certificates whose Gram matrices are arrowheads.

    The same proof as :func:`verify_batch` in ``O(n)`` per certificate,
    for constraints without cross terms (``constraint.separable``), whose
    ``G = sign P_u + diag(sigma, -eps - sum(sigma))`` and
    ``M = |T|^T gram_abs |T|`` have exact zeros off the diagonal, last row
    and last column.

    Parameters
    ----------
    constraint
        The constraint's numeric template (``rounding_ops``, ``gram_abs``).
    parameters
        ``(K, p)`` measurement parameters, one row per certificate.
    lo, hi
        ``(K, n)`` boxes.
    G, M
        The certificates' Gram matrices, computed as :func:`verify_batch` does
        (``sign * normalise(F)`` plus the multipliers; :func:`transform_abs`
        of ``gram_abs``).
    sigma, eps
        ``(K, n)`` and ``(K,)`` multipliers.
    """
    K = eps.shape[0]
    if K == 0:
        return np.zeros(0, dtype=bool)
    well_formed = _well_formed(sigma, eps)
    with np.errstate(over="ignore", invalid="ignore"):
        diag_abs = np.abs(np.concatenate([G.diag, G.corner[:, None]], axis=1))
        alpha = _margin_of(diag_abs, M.frobenius(), sigma, eps, constraint.rounding_ops)
        alpha += 2.0 * _underflow_bound(constraint, parameters, lo, hi)
        shifted = Arrowhead(G.diag - alpha[:, None], G.col, G.corner - alpha)
        return np.asarray(well_formed & arrowhead_cholesky_succeeds(shifted), dtype=bool)


def exact_positive_definite(G: Sequence[Sequence[Fraction]]) -> bool:
    """Exact LDL^T test: True iff the rational symmetric matrix ``G`` is positive definite."""
    A = [list(row) for row in G]
    m = len(A)
    for j in range(m):
        pivot = A[j][j]
        if pivot <= 0:
            return False
        for i in range(j + 1, m):
            factor = A[i][j] / pivot
            if factor:
                for k in range(j + 1, m):
                    A[i][k] -= factor * A[j][k]
    return True


def _verify_exact_one(
    constraint: GramTemplate,
    theta: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    sign: float,
    sigma: FloatArray,
    eps: float,
) -> bool:
    assert constraint.exact_gram is not None
    F = constraint.exact_gram([Fraction(float(v)) for v in theta])
    n = lo.shape[0]
    c = [(Fraction(float(a)) + Fraction(float(b))) / 2 for a, b in zip(lo, hi, strict=True)]
    h = [(Fraction(float(b)) - Fraction(float(a))) / 2 for a, b in zip(lo, hi, strict=True)]
    T = [[Fraction(0)] * (n + 1) for _ in range(n + 1)]
    for j in range(n):
        T[j][j] = h[j]
        T[j][n] = c[j]
    T[n][n] = Fraction(1)
    s = Fraction(int(sign))
    FT = [
        [sum((F[i][k] * T[k][j] for k in range(n + 1)), Fraction(0)) for j in range(n + 1)]
        for i in range(n + 1)
    ]
    G = [
        [s * sum((T[k][i] * FT[k][j] for k in range(n + 1)), Fraction(0)) for j in range(n + 1)]
        for i in range(n + 1)
    ]
    sig = [Fraction(float(v)) for v in sigma]
    for j in range(n):
        G[j][j] += sig[j]
    G[n][n] -= Fraction(float(eps)) + sum(sig, Fraction(0))
    return exact_positive_definite(G)


@dataclass(frozen=True)
class Certificate:
    """A positivity certificate for one (box, measurement, constraint) triple.

    ``sign * f(x; parameters) >= eps > 0`` on the box, proven by the
    normalised multipliers ``sigma`` (see the module docstring).
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    parameters: tuple[float, ...]
    sign: int
    sigma: tuple[float, ...]
    eps: float

    @property
    def sigma_original(self) -> tuple[float, ...]:
        """Multipliers of the original membership functions ``(x_j - lo_j)(hi_j - x_j)``."""
        h = (np.asarray(self.hi) - np.asarray(self.lo)) / 2
        return tuple(float(v) for v in np.asarray(self.sigma) / h**2)

    def gram(self, constraint: GramTemplate) -> FloatArray:
        """The certificate's Gram matrix ``G`` in normalised coordinates."""
        P_u = normalise(
            constraint.gram(np.asarray([self.parameters], float)),
            np.asarray([self.lo], float),
            np.asarray([self.hi], float),
        )
        G = certificate_gram(
            self.sign * P_u, np.asarray([self.sigma], float), np.asarray([self.eps], float)
        )
        return np.asarray(G[0], dtype=np.float64)


def verify_certificate(
    certificate: Certificate, constraint: GramTemplate, mode: VerifyMode = "margin"
) -> bool:
    """Verify one certificate (see :func:`verify_batch`)."""
    ok = verify_batch(
        constraint,
        np.asarray([certificate.parameters], float),
        np.asarray([certificate.lo], float),
        np.asarray([certificate.hi], float),
        np.asarray([float(certificate.sign)]),
        np.asarray([certificate.sigma], float),
        np.asarray([certificate.eps], float),
        mode=mode,
    )
    return bool(ok[0])
