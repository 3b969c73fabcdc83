"""Soundness on near-tie pairs, checked against exact rational geometry (the fast tier).

The generator, the exact checker and the pipeline runner are in
``near_tie_pairs`` (shared with ``benchmarks/bench_soundness.py``, the full
sweep of 10^6 pairs per family).  Here each range family gets 20 000 pairs
(separable, batched), of which the first 2 000 go to clarabel and the first
500 to scs, all within 1e-12..1e-3 relative of ``d_min^2`` or ``d_max^2``, at
offsets up to 1e6 with boxes down to 1e-9 wide.  Each backend runs through the
engine's own per-pair pipeline (``SearchContext.test_pairs``, certificate
verification included).

Failures are wrong answers only: a *false prune* (a verified certificate for a
measurement the exact geometry finds consistent with the box), or a backend
missing a pair far outside its documented tolerance.  How many near ties an
iterative solver leaves undecided depends on its version, so for clarabel and
scs only a loose bound is asserted.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from near_tie_pairs import (
    DELTA_RANGE,
    FAMILY_NAMES,
    UNIT_ROUNDOFF,
    ExactGeometry,
    NearTiePairs,
    PipelineResult,
    audit,
    exact_inconsistent,
    exact_inconsistent_fraction,
    near_tie_pairs,
    run_pipeline,
)

SEED = 20250612
PAIRS = 20_000
COUNTS = {"separable": PAIRS, "batched": PAIRS, "clarabel": 2_000, "scs": 500}
FAMILIES = list(FAMILY_NAMES)
#: ``separable`` decides (certifies) every exactly inconsistent pair whose margin
#: ``min |R^2 - d^2|`` exceeds this times the data magnitude squared (the largest
#: coordinate or radius): its closed form is exact, and the verifier's rounding
#: bound is a few thousand unit roundoffs of the data (worst miss seen in the full
#: sweep: about 5e3 u, u = 2^-53).  Loose by a factor of about 20.
SEPARABLE_TOLERANCE = 1e5 * UNIT_ROUNDOFF
#: ``batched`` proposes certificates only above ``certify_threshold = 1e-8`` of
#: the problem's scale (worst miss seen in the full sweep: about 4e-8 of the data
#: magnitude squared).
BATCHED_TOLERANCE = 1e-6
#: Clearly decidable pairs, for the loose bound on the iterative SDP solvers.
CLEAR = 1e-6


@cache
def family_pairs(family: str) -> tuple[NearTiePairs, ExactGeometry]:
    pairs = near_tie_pairs(family, PAIRS, SEED)
    return pairs, exact_inconsistent(pairs)


@cache
def pipeline(family: str, backend: str) -> PipelineResult:
    pairs, _ = family_pairs(family)
    return run_pipeline(pairs.take(np.arange(COUNTS[backend])), backend)


@pytest.mark.parametrize("family", FAMILIES)
def test_pairs_are_near_ties_of_every_kind(family: str) -> None:
    pairs, geometry = family_pairs(family)
    assert len(pairs) == PAIRS
    assert np.all(pairs.lo < pairs.hi)
    width = pairs.hi - pairs.lo
    assert width.min() < 1e-8 and width.max() > 10.0
    centre = np.abs(pairs.lo + pairs.hi) / 2
    assert centre.max() > 1e5
    low, high = DELTA_RANGE
    size = np.abs(pairs.delta)
    assert np.all((size >= low) & (size <= high))
    assert 0.4 < np.mean(pairs.delta > 0) < 0.6
    assert 0.3 < np.mean(pairs.target == 0) < 0.7  # d_min and d_max ties
    # Both answers are common: the sweep sits on the decision boundary.
    assert 0.2 < geometry.inconsistent.mean() < 0.8
    # Many pairs are far closer to a tie than any relative 1e-6 of the data.
    rel = np.abs(geometry.relative)
    assert np.mean(rel < 1e-12) > 0.2 and np.mean(rel > 1e-9) > 0.2
    if pairs.bounded:
        assert set(np.unique(pairs.radius)) == {1, 2}  # outer and inner radii tied
        r_lo = pairs.theta[:, -1]
        assert np.sum(r_lo == 0.0) > 50  # the clamp r_lo = max(r - e, 0) is exercised
    # Deterministic: the same seed gives the same pairs.
    again = near_tie_pairs(family, 1_000, SEED)
    first = near_tie_pairs(family, 1_000, SEED)
    assert np.array_equal(again.theta, first.theta) and np.array_equal(again.lo, first.lo)


@pytest.mark.parametrize("family", FAMILIES)
def test_exact_geometry_agrees_with_fractions(family: str) -> None:
    pairs, geometry = family_pairs(family)
    closest = np.argsort(np.abs(geometry.relative))[:500]
    rows = np.unique(np.concatenate([closest, np.arange(0, len(pairs), 40)]))
    reference = exact_inconsistent_fraction(pairs, rows)
    assert np.array_equal(reference, geometry.inconsistent[rows])
    assert not np.any(np.isnan(geometry.relative))
    # The margin's sign is the answer.
    assert np.array_equal(geometry.relative > 0, geometry.inconsistent)


@pytest.mark.parametrize("backend", list(COUNTS))
@pytest.mark.parametrize("family", FAMILIES)
def test_no_false_prunes(family: str, backend: str) -> None:
    pairs, geometry = family_pairs(family)
    count = COUNTS[backend]
    result = pipeline(family, backend)
    row = audit(pairs.take(np.arange(count)), geometry.prefix(count), result, backend)
    assert row.false_prunes.size == 0, (
        f"{family} / {backend}: {row.false_prunes.size} false prunes "
        f"(certified although exactly consistent), first rows {row.false_prunes[:5]}"
    )
    # Not vacuous: the pipeline certifies a good share of the inconsistent pairs,
    # and every certificate counted by the engine is one of them.
    assert row.certified > 0.25 * row.geometric
    assert result.stats["certificates"] == row.certified


@pytest.mark.parametrize("family", FAMILIES)
def test_separable_decides_every_pair_beyond_its_tolerance(family: str) -> None:
    _, geometry = family_pairs(family)
    result = pipeline(family, "separable")
    rel = geometry.relative
    beyond = geometry.inconsistent & (rel > SEPARABLE_TOLERANCE)
    missed = np.flatnonzero(beyond & ~result.certified)
    assert missed.size == 0, f"{family}: separable missed {missed.size} clear pairs {missed[:5]}"
    assert beyond.sum() > 0.3 * geometry.inconsistent.sum()  # the guarantee is not vacuous


@pytest.mark.parametrize("family", FAMILIES)
def test_batched_decides_every_pair_beyond_its_threshold(family: str) -> None:
    _, geometry = family_pairs(family)
    result = pipeline(family, "batched")
    beyond = geometry.inconsistent & (geometry.relative > BATCHED_TOLERANCE)
    missed = np.flatnonzero(beyond & ~result.certified)
    assert missed.size == 0, f"{family}: batched missed {missed.size} clear pairs {missed[:5]}"
    assert beyond.sum() > 0.1 * geometry.inconsistent.sum()


@pytest.mark.parametrize("backend", ["clarabel", "scs"])
@pytest.mark.parametrize("family", FAMILIES)
def test_iterative_solvers_leave_few_clear_pairs_undecided(family: str, backend: str) -> None:
    _, geometry = family_pairs(family)
    count = COUNTS[backend]
    result = pipeline(family, backend)
    clear = geometry.prefix(count)
    beyond = clear.inconsistent & (clear.relative > CLEAR)
    missed = int(np.sum(beyond & ~result.certified))
    # Loose on purpose: the count depends on the solver's version.
    assert missed <= 0.25 * beyond.sum(), f"{family} / {backend}: {missed} of {beyond.sum()}"
