"""Families, known-answer pair types and sizes shared by the core tests.

A module of its own (not conftest) so that test modules import it by a name
no other test suite uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import sympy
from core_helpers import RangePairs
from numpy.typing import NDArray

from sosbox import ConstraintFamily, QuadraticConstraint
from sosbox.core.decisions import Decisions
from sosbox.core.normal_form import normalise, sample_values

FloatArray = NDArray[np.float64]

#: Known-answer sizes: every built-in backend decides all 10 400 pairs (the issue
#: asks for at least 10 000); ``SUBSET[name]`` could limit a backend to the first
#: pairs of each dimension.  Every built-in backend must be listed here.
KNOWN_ANSWER_PAIRS = {2: 5_200, 3: 5_200}
SUBSET: dict[str, int | None] = {
    "separable": None,
    "auto": None,
    "batched": None,
    "clarabel": None,
    "scs": None,
    "cvxpy": None,
}


@cache
def range_family(dim: int) -> QuadraticConstraint:
    """``r^2 - |x - p|^2 = 0`` in ``dim`` dimensions, parameters ``(p_1, ..., p_n, r)``."""
    xs = sympy.symbols(f"x0:{dim}")
    ps = sympy.symbols(f"p0:{dim}")
    r = sympy.Symbol("r")
    expr = r**2 - sum(((x - p) ** 2 for x, p in zip(xs, ps, strict=True)), sympy.Integer(0))
    return QuadraticConstraint(f"test-range{dim}d", xs, (*ps, r), expr, kind="eq")


@cache
def bounded_range_family() -> ConstraintFamily:
    """``|x - p| in [r - e, r + e]`` in 2D: two ``ge`` constraints, parameters (px, py, r, e)."""
    x, y, px, py, r, e = sympy.symbols("x y px py r e")
    d2 = (x - px) ** 2 + (y - py) ** 2
    return ConstraintFamily(
        "test-bounded-range2d",
        (x, y),
        (px, py, r, e),
        [((r + e) ** 2 - d2, "ge"), (d2 - (r - e) ** 2, "ge")],
    )


@dataclass(frozen=True)
class NormalisedPairs:
    """Known-answer pairs in the form the engine hands to a backend."""

    pairs: RangePairs
    problems: FloatArray  # sign * normalised Gram matrices
    sign: FloatArray


def normalised_pairs(family: QuadraticConstraint, pairs: RangePairs) -> NormalisedPairs:
    """Normalise and choose the sign from sample values, as ``engine/pair_test.py`` does."""
    constraint = family.template.constraints[0]
    P_u = normalise(constraint.gram(pairs.theta), pairs.lo, pairs.hi)
    values = sample_values(P_u)
    sign = np.where(np.all(values > 0.0, axis=1), 1.0, -1.0)
    return NormalisedPairs(pairs, P_u * sign[:, None, None], sign)


@dataclass(frozen=True)
class BackendRun:
    """One backend's decisions on the first ``count`` known-answer pairs of a dimension."""

    backend: str
    dim: int
    count: int
    decisions: Decisions
