"""Shared fixtures of the core test suite.

The range families are built here with :class:`sosbox.QuadraticConstraint`
directly (the suite does not depend on the range-only plugin).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np
import pytest
import sympy
from core_helpers import RangePairs, random_range_pairs
from numpy.typing import NDArray

from sosbox import ConstraintFamily, QuadraticConstraint
from sosbox.core.decisions import Decisions
from sosbox.core.normal_form import normalise, sample_values
from sosbox.plugins.manager import Registry, get_registry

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


@pytest.fixture(scope="session")
def bounded_range2d() -> ConstraintFamily:
    return bounded_range_family()


@pytest.fixture(scope="session")
def range2d() -> QuadraticConstraint:
    return range_family(2)


@pytest.fixture(scope="session")
def range3d() -> QuadraticConstraint:
    return range_family(3)


@pytest.fixture(scope="session")
def range_of() -> Callable[[int], QuadraticConstraint]:
    """``range_of(n)``: the n-dimensional range family."""
    return range_family


@pytest.fixture(scope="session")
def registry() -> Registry:
    """The process-wide registry, entry-point plugins (the test plugin) included."""
    return get_registry()


@dataclass(frozen=True)
class NormalisedPairs:
    """Known-answer pairs in the form the engine hands to a backend."""

    pairs: RangePairs
    problems: FloatArray  # sign * normalised Gram matrices
    sign: FloatArray


def normalised_pairs(family: QuadraticConstraint, pairs: RangePairs) -> NormalisedPairs:
    """Normalise and choose the sign from sample values, as ``engine/search.py`` does."""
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


@pytest.fixture(scope="session")
def known_answer_pairs() -> dict[int, NormalisedPairs]:
    """10 400 pairs, 2D and 3D (fixed seed)."""
    rng = np.random.default_rng(20240917)
    return {
        dim: normalised_pairs(range_family(dim), random_range_pairs(rng, dim, count))
        for dim, count in KNOWN_ANSWER_PAIRS.items()
    }


@pytest.fixture(scope="session")
def known_answer_runs(
    known_answer_pairs: dict[int, NormalisedPairs], registry: Registry
) -> dict[tuple[str, int], BackendRun]:
    """Every built-in backend's decisions on the known-answer pairs (computed once)."""
    runs: dict[tuple[str, int], BackendRun] = {}
    for name, subset in SUBSET.items():
        for dim, data in known_answer_pairs.items():
            backend = registry.backends.get(name).factory(range_family(dim).template, {})
            count = len(data.pairs) if subset is None else subset
            runs[name, dim] = BackendRun(name, dim, count, backend.decide(data.problems[:count]))
    return runs
