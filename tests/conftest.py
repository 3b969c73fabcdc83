"""Shared fixtures of the core test suite.

The range families come from ``suite_support`` and are built there with
:class:`sosbox.QuadraticConstraint` directly (the suite does not depend on the
range-only plugin).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from core_helpers import random_range_pairs
from numpy.typing import NDArray
from suite_support import (
    KNOWN_ANSWER_PAIRS,
    SUBSET,
    BackendRun,
    NormalisedPairs,
    bounded_range_family,
    normalised_pairs,
    range_family,
)

from sosbox import ConstraintFamily, QuadraticConstraint
from sosbox.plugins.manager import Registry, get_registry

FloatArray = NDArray[np.float64]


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
