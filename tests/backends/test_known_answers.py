"""Known-answer suite every built-in backend must pass.

The independent expectation is the exact geometric answer: a range ``r`` is
inconsistent with box ``B`` iff ``r < d_min(p, B)`` or ``r > d_max(p, B)``,
computed in plain numpy (``core_helpers.distance_bounds``).  The pairs (fixed
seed, see ``conftest.known_answer_pairs``) are 5 200 in 2D and 5 200 in 3D,
each at least 1e-4 box diagonals away from a tie, normalised and signed the way
``engine/pair_test.py`` does before calling a backend.

Every built-in backend answers all 10 400 pairs (scs and cvxpy take about
20 s of the suite together) and every built-in backend must be in the suite.
A wrong answer fails the suite; an undecided one (an iterative solver that
stops short) is sound and only loosely bounded, since the count depends on the
solver's version.  Pairs whose sample values change sign are included too: a backend must
not certify them either.
"""

from __future__ import annotations

import numpy as np
import pytest
from core_helpers import distance_bounds
from suite_support import SUBSET, BackendRun, NormalisedPairs

from sosbox.core.decisions import Status
from sosbox.plugins.manager import Registry

BACKENDS = list(SUBSET)
#: One worker computes the known-answer runs (a session fixture, ~35 s) for every test
#: that needs them, instead of each xdist worker computing its own copy.
pytestmark = pytest.mark.xdist_group("known_answers")
SDP_BACKENDS = [name for name in BACKENDS if name != "separable"]
DIMS = [2, 3]


def test_every_builtin_backend_is_in_the_suite(registry: Registry) -> None:
    builtins = {
        name
        for name in registry.backends.names()
        if registry.backends.origins[name] == "sosbox (built-in)"
    }
    assert builtins == set(SUBSET)
    assert {"separable", "clarabel", "scs", "cvxpy"} <= builtins


def test_suite_is_large_balanced_and_away_from_ties(
    known_answer_pairs: dict[int, NormalisedPairs],
) -> None:
    total = sum(len(d.pairs) for d in known_answer_pairs.values())
    assert total >= 10_000
    for dim, data in known_answer_pairs.items():
        pairs = data.pairs
        assert pairs.dim == dim and pairs.lo.shape == (len(pairs), dim)
        # The label is re-derived here from the stored data, not trusted.
        d_min, d_max = distance_bounds(pairs.theta[:, :dim], pairs.lo, pairs.hi)
        r = pairs.theta[:, dim]
        assert np.array_equal(pairs.inconsistent, (r < d_min) | (r > d_max))
        scale = np.linalg.norm(pairs.hi - pairs.lo, axis=1)
        assert np.all(np.minimum(np.abs(r - d_min), np.abs(r - d_max)) >= 1e-4 * scale)
        # Both answers are common and many pairs are near a tie (the hard cases).
        assert 0.3 < pairs.inconsistent.mean() < 0.8
        assert np.mean(pairs.tie < 1e-2) > 0.3
        assert np.sum(r < d_min) > 500 and np.sum(r > d_max) > 500


def _run(runs: dict[tuple[str, int], BackendRun], name: str, dim: int) -> BackendRun:
    run = runs[name, dim]
    expected = SUBSET[name]
    assert run.count == (expected if expected is not None else run.count)
    assert len(run.decisions) == run.count
    return run


@pytest.mark.parametrize("dim", DIMS)
def test_separable_is_exact(
    dim: int,
    known_answer_pairs: dict[int, NormalisedPairs],
    known_answer_runs: dict[tuple[str, int], BackendRun],
) -> None:
    run = _run(known_answer_runs, "separable", dim)
    expected = known_answer_pairs[dim].pairs.inconsistent
    assert run.count == len(expected)
    status = run.decisions.status
    assert set(np.unique(status)) <= {Status.INCONSISTENT, Status.NO_CERTIFICATE}
    wrong = np.flatnonzero((status == Status.INCONSISTENT) != expected)
    assert wrong.size == 0, f"{wrong.size} disagreements with the geometry, first {wrong[:5]}"


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("name", BACKENDS)
def test_never_inconsistent_when_geometry_says_consistent(
    name: str,
    dim: int,
    known_answer_pairs: dict[int, NormalisedPairs],
    known_answer_runs: dict[tuple[str, int], BackendRun],
) -> None:
    run = _run(known_answer_runs, name, dim)
    consistent = ~known_answer_pairs[dim].pairs.inconsistent[: run.count]
    false_claims = np.flatnonzero(consistent & (run.decisions.status == Status.INCONSISTENT))
    assert false_claims.size == 0, f"{name} {dim}D claims outliers at {false_claims[:5]}"


#: Iterative solvers may leave a few pairs undecided, and how many depends on
#: their version (scs 3.3.2 leaves 1 of 5 200 where 3.3.1 leaves none).  An
#: undecided pair is sound (it never prunes), so only a loose bound is asserted;
#: wrong answers must be zero.  ``benchmarks/bench_backends.py`` reports the counts.
MAX_UNDECIDED_FRACTION = 0.01


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("name", SDP_BACKENDS)
def test_sdp_backend_agrees_with_separable(
    name: str,
    dim: int,
    known_answer_pairs: dict[int, NormalisedPairs],
    known_answer_runs: dict[tuple[str, int], BackendRun],
) -> None:
    run = _run(known_answer_runs, name, dim)
    reference = known_answer_runs["separable", dim].decisions.status[: run.count]
    expected = known_answer_pairs[dim].pairs.inconsistent[: run.count]
    status = run.decisions.status
    decided = status != Status.UNDECIDED
    undecided = int(np.sum(~decided))
    assert undecided <= MAX_UNDECIDED_FRACTION * run.count, (
        f"{name} {dim}D left {undecided}/{run.count} pairs undecided"
    )
    wrong = np.flatnonzero(decided & (status != reference))
    assert wrong.size == 0, f"{name} {dim}D disagrees with separable on {wrong.size} pairs"
    assert np.array_equal((status == Status.INCONSISTENT)[decided], expected[decided])
