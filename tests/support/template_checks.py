"""Checks that a numeric template is the sympy derivation's, entry by entry.

Shared by the core tests (``test_polynomial_templates.py``) and the range
plugin's (``test_generated_families.py``), which import it by this name.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from numpy.typing import NDArray

from sosbox import FamilyTemplate

__all__ = ["UNIT_ROUNDOFF", "assert_same_template", "gamma", "random_parameters"]

FloatArray = NDArray[np.float64]
UNIT_ROUNDOFF = 2.0**-53


def gamma(k: int) -> float:
    """``gamma_k = k u / (1 - k u)``: the relative error bound of ``k`` rounded operations."""
    return k * UNIT_ROUNDOFF / (1 - k * UNIT_ROUNDOFF)


def random_parameters(rng: np.random.Generator, n: int, p: int) -> FloatArray:
    """``(n, p)`` parameters of random sign and magnitude (1e-3 to 1e6), some exactly 0 or 1."""
    theta = rng.choice([-1.0, 1.0], size=(n, p)) * 10.0 ** rng.uniform(-3, 6, size=(n, p))
    special = rng.random(size=(n, p))
    theta[special < 0.03] = 0.0
    theta[(special >= 0.03) & (special < 0.06)] = 1.0
    return theta


def assert_same_template(
    numeric: FamilyTemplate,
    derived: FamilyTemplate,
    rng: np.random.Generator,
    n: int = 2_000,
    n_exact: int = 40,
) -> None:
    """``numeric`` is ``derived`` (sympy's) for random parameters, with bounds at least as large.

    * names, variables, parameters, description, kinds and separability equal;
    * ``rounding_ops`` and ``gram_abs`` at least the derived ones (``gram_abs``
      within a few units of rounding of them);
    * ``gram`` within the rounding bound of the exact value (checked in
      rationals) and of the derived ``gram``;
    * ``exact_gram`` identical, at float and at small rational parameters.
    """
    assert (numeric.name, numeric.variables, numeric.parameters, numeric.description) == (
        derived.name,
        derived.variables,
        derived.parameters,
        derived.description,
    )
    assert len(numeric.constraints) == len(derived.constraints)
    p = numeric.n_parameters
    theta = random_parameters(rng, n, p)
    for mine, theirs in zip(numeric.constraints, derived.constraints, strict=True):
        assert mine.kind == theirs.kind
        assert mine.separable == theirs.separable
        assert mine.rounding_ops >= theirs.rounding_ops
        assert mine.exact_gram is not None and theirs.exact_gram is not None
        F, F_derived = mine.gram(theta), theirs.gram(theta)
        A, A_derived = mine.gram_abs(theta), theirs.gram_abs(theta)
        assert F.shape == F_derived.shape == A.shape == (n, numeric.dim + 1, numeric.dim + 1)
        assert np.all(A_derived <= A), "gram_abs below the sympy template's"
        assert np.all(A_derived * (1 + 8 * mine.rounding_ops * UNIT_ROUNDOFF) >= A)
        assert np.all(np.abs(F) <= A)
        bound = gamma(mine.rounding_ops) * A
        assert np.all(np.abs(F - F_derived) <= 2 * bound)
        for k in rng.choice(n, size=min(n_exact, n), replace=False):
            row = [Fraction(float(v)) for v in theta[k]]
            exact = mine.exact_gram(row)
            assert exact == theirs.exact_gram(row)
            for i, line in enumerate(exact):
                for j, value in enumerate(line):
                    assert abs(Fraction(float(F[k, i, j])) - value) <= Fraction(bound[k, i, j])
        for _ in range(10):
            q = [Fraction(int(rng.integers(-60, 60)), int(rng.integers(1, 30))) for _ in range(p)]
            assert mine.exact_gram(q) == theirs.exact_gram(q)
