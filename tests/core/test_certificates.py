"""Certificates: verification of everything the backends return, tampering, exact mode.

The certificates come from the known-answer suite (see ``test_known_answers``).
Tampered certificates are built so that no valid certificate can exist, by an
argument independent of the verifier:

* ``sum(sigma) >= P_nn``: then ``G_nn = P_nn - eps - sum(sigma) < 0``;
* ``eps > min_B p``: then ``p - eps < 0`` somewhere on the box, while a valid
  certificate gives ``p - eps >= sum sigma_j g_j >= 0`` there (the minimum is
  the geometric one, ``r^2 - d_max^2`` or ``d_min^2 - r^2``);
* a flipped sign certifies ``-p``, which is negative on the box;
* a negative (or non-finite) multiplier or ``eps <= 0`` is not a certificate.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy
from core_helpers import distance_bounds
from numpy.typing import NDArray
from suite_support import SUBSET, BackendRun, NormalisedPairs, range_family

from sosbox import ConfigError, QuadraticConstraint
from sosbox.core.certificate import Certificate, verify_batch, verify_certificate
from sosbox.core.decisions import Status

FloatArray = NDArray[np.float64]
#: One worker computes the known-answer runs (a session fixture, ~35 s) for every test
#: that needs them, instead of each xdist worker computing its own copy.
pytestmark = pytest.mark.xdist_group("known_answers")
DIMS = [2, 3]


def _certified(
    run: BackendRun, data: NormalisedPairs
) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    idx = np.flatnonzero(run.decisions.status == Status.INCONSISTENT)
    return idx, run.decisions.sigma[idx], run.decisions.eps[idx]


def _verify(
    dim: int,
    data: NormalisedPairs,
    idx: NDArray[np.int64],
    sigma: FloatArray,
    eps: FloatArray,
    sign: FloatArray | None = None,
    mode: str = "margin",
) -> NDArray[np.bool_]:
    pairs = data.pairs
    return verify_batch(
        range_family(dim).template.constraints[0],
        pairs.theta[idx],
        pairs.lo[idx],
        pairs.hi[idx],
        data.sign[idx] if sign is None else sign,
        sigma,
        eps,
        mode="exact" if mode == "exact" else "margin",
    )


def _minimum_on_box(data: NormalisedPairs, idx: NDArray[np.int64], dim: int) -> FloatArray:
    """Geometric minimum over the box of the certified polynomial ``sign * f``."""
    pairs = data.pairs
    d_min, d_max = distance_bounds(pairs.theta[idx, :dim], pairs.lo[idx], pairs.hi[idx])
    r = pairs.theta[idx, dim]
    return np.asarray(np.where(data.sign[idx] > 0, r**2 - d_max**2, d_min**2 - r**2), np.float64)


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("name", list(SUBSET))
def test_every_returned_certificate_verifies(
    name: str,
    dim: int,
    known_answer_pairs: dict[int, NormalisedPairs],
    known_answer_runs: dict[tuple[str, int], BackendRun],
) -> None:
    data = known_answer_pairs[dim]
    idx, sigma, eps = _certified(known_answer_runs[name, dim], data)
    assert idx.size > 0.3 * known_answer_runs[name, dim].count
    ok = _verify(dim, data, idx, sigma, eps)
    assert ok.all(), f"{name} {dim}D: {np.sum(~ok)}/{ok.size} certificates fail verification"
    # Each one also proves the positivity the geometry says it proves.
    assert np.all(_minimum_on_box(data, idx, dim) > 0.0)


@pytest.fixture(scope="module", params=DIMS)
def separable_certificates(
    request: pytest.FixtureRequest,
    known_answer_pairs: dict[int, NormalisedPairs],
    known_answer_runs: dict[tuple[str, int], BackendRun],
) -> tuple[int, NormalisedPairs, NDArray[np.int64], FloatArray, FloatArray]:
    dim = int(request.param)
    data = known_answer_pairs[dim]
    idx, sigma, eps = _certified(known_answer_runs["separable", dim], data)
    return dim, data, idx[:800], sigma[:800], eps[:800]


def test_tampered_certificates_fail(
    separable_certificates: tuple[int, NormalisedPairs, NDArray[np.int64], FloatArray, FloatArray],
) -> None:
    dim, data, idx, sigma, eps = separable_certificates
    assert _verify(dim, data, idx, sigma, eps).all()
    P_nn = data.problems[idx, dim, dim]

    pushed = sigma.copy()
    pushed[:, 0] += np.maximum(P_nn, 0.0) * 1.001 + 1e-9
    assert not _verify(dim, data, idx, pushed, eps).any(), "sigma perturbed"

    # eps beyond the minimum of p over the box, in normalised units (same minimum).
    too_big = _minimum_on_box(data, idx, dim) * 1.01
    assert not _verify(dim, data, idx, sigma, too_big).any(), "eps beyond the minimum"

    assert not _verify(dim, data, idx, sigma, eps, sign=-data.sign[idx]).any(), "sign flipped"

    negative = sigma.copy()
    negative[:, -1] = -1e-3
    assert not _verify(dim, data, idx, negative, eps).any(), "negative sigma"

    nan_sigma = sigma.copy()
    nan_sigma[:, 0] = np.nan
    assert not _verify(dim, data, idx, nan_sigma, eps).any(), "NaN sigma"
    assert not _verify(dim, data, idx, sigma, np.zeros_like(eps)).any(), "eps = 0"
    assert not _verify(dim, data, idx, sigma, -eps).any(), "eps < 0"
    assert not _verify(dim, data, idx, sigma, eps, sign=2.0 * data.sign[idx]).any(), "sign 2"


def test_exact_verification_agrees_with_margin(
    separable_certificates: tuple[int, NormalisedPairs, NDArray[np.int64], FloatArray, FloatArray],
) -> None:
    dim, data, idx, sigma, eps = separable_certificates
    rng = np.random.default_rng(7)
    pick = rng.choice(idx.size, 150, replace=False)
    idx, sigma, eps = idx[pick], sigma[pick], eps[pick]
    minimum = _minimum_on_box(data, idx, dim)
    # Half valid, a quarter with eps beyond the minimum, a quarter with a flipped sign.
    k = idx.size
    bad_eps = np.arange(k) % 4 == 1
    bad_sign = np.arange(k) % 4 == 3
    eps_t = np.where(bad_eps, 1.01 * minimum, eps)
    sign_t = np.where(bad_sign, -data.sign[idx], data.sign[idx])
    margin = _verify(dim, data, idx, sigma, eps_t, sign=sign_t)
    exact = _verify(dim, data, idx, sigma, eps_t, sign=sign_t, mode="exact")
    assert np.array_equal(margin, exact)
    assert np.array_equal(exact, ~(bad_eps | bad_sign))


def test_exact_mode_refused_for_non_polynomial_entries() -> None:
    x, a = sympy.symbols("x a")
    family = QuadraticConstraint("sqrt-param", (x,), (a,), x**2 - sympy.sqrt(a), kind="eq")
    constraint = family.template.constraints[0]
    assert constraint.exact_gram is None and not family.template.exact_available
    one = np.ones((1, 1))
    with pytest.raises(ConfigError, match="exact"):
        verify_batch(constraint, one, -one, one, np.ones(1), one, np.ones(1), mode="exact")
    with pytest.raises(ConfigError, match="unknown verify mode"):
        verify_batch(constraint, one, -one, one, np.ones(1), one, np.ones(1), mode="fast")  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["separable", "clarabel"])
def test_certificate_gram_and_polynomial_identity(
    name: str,
    separable_certificates: tuple[int, NormalisedPairs, NDArray[np.int64], FloatArray, FloatArray],
    known_answer_runs: dict[tuple[str, int], BackendRun],
) -> None:
    dim, data, _, _, _ = separable_certificates
    idx, sigma, eps = _certified(known_answer_runs[name, dim], data)
    assert idx.size >= 60, f"{name} {dim}D returned only {idx.size} certificates"
    pairs = data.pairs
    constraint = range_family(dim).template.constraints[0]
    rng = np.random.default_rng(11)
    checked = 0
    for k in rng.choice(idx.size, 60, replace=False):
        i = int(idx[k])
        cert = Certificate(
            lo=tuple(pairs.lo[i]),
            hi=tuple(pairs.hi[i]),
            parameters=tuple(pairs.theta[i]),
            sign=int(data.sign[i]),
            sigma=tuple(sigma[k]),
            eps=float(eps[k]),
        )
        assert verify_certificate(cert, constraint)
        assert verify_certificate(cert, constraint, mode="exact")
        G = cert.gram(constraint)
        assert np.allclose(G, G.T)
        assert np.linalg.eigvalsh(G).min() > 0.0
        lo, hi = np.asarray(cert.lo), np.asarray(cert.hi)
        c, h = (lo + hi) / 2, (hi - lo) / 2
        p, r = np.asarray(cert.parameters[:dim]), cert.parameters[dim]
        s_orig = np.asarray(cert.sigma_original)
        assert np.allclose(s_orig * h**2, sigma[k])
        # Points inside and outside the box: the identity is polynomial, it holds everywhere.
        X = c + h * rng.uniform(-3.0, 3.0, (20, dim))
        poly = cert.sign * (r**2 - np.sum((X - p) ** 2, axis=1))
        membership = (X - lo) * (hi - X)
        lhs = poly - cert.eps - membership @ s_orig
        U = np.column_stack([(X - c) / h, np.ones(len(X))])
        rhs = np.einsum("ki,ij,kj->k", U, G, U)
        scale = r**2 + np.sum((X - p) ** 2, axis=1) + np.abs(membership) @ s_orig + cert.eps
        assert np.all(np.abs(lhs - rhs) <= 1e-9 * scale)
        # Inside the box the certified polynomial is at least eps.
        inside = c + h * rng.uniform(-1.0, 1.0, (50, dim))
        values = cert.sign * (r**2 - np.sum((inside - p) ** 2, axis=1))
        assert np.all(values >= cert.eps * (1 - 1e-9))
        checked += 1
    assert checked == 60
