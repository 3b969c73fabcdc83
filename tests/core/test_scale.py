"""Verification at every scale: tiny data, huge data, and the units of the data.

Scaling every coordinate and range of an instance by an exact power of two
changes no answer of the geometry, so it must change no verdict that the
verifier accepts.  Below about 1e-154 the squares of the Gram entries
underflow, and below 2^-1022 every operation may lose absolute precision:
the margin must cover both (a false prune here is a verified certificate for
a measurement the exact rational geometry calls consistent).  Above about
1e154 the squares overflow: such data is refused, never searched in ``inf``
arithmetic.
"""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest
from core_helpers import RangePairs, distance_bounds, random_range_pairs
from suite_support import normalised_pairs, range_family

import sosbox
from sosbox.core.certificate import verify_batch
from sosbox.core.decisions import Status
from sosbox.errors import DataError
from sosbox.plugins.manager import Registry

SCALES = [-270, -300, -400, -520]


def _exact_consistent(lo: np.ndarray, hi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``d_min^2 <= r^2 <= d_max^2`` in rational arithmetic, per pair."""
    dim = lo.shape[1]
    answers = []
    for box_lo, box_hi, row in zip(lo, hi, theta, strict=True):
        a = [Fraction(v) for v in box_lo]
        b = [Fraction(v) for v in box_hi]
        p = [Fraction(v) for v in row[:dim]]
        corners = list(zip(a, b, p, strict=True))
        near = sum(max(a_j - p_j, p_j - b_j, Fraction(0)) ** 2 for a_j, b_j, p_j in corners)
        far = sum(max(abs(p_j - a_j), abs(p_j - b_j)) ** 2 for a_j, b_j, p_j in corners)
        answers.append(near <= Fraction(row[dim]) ** 2 <= far)
    return np.asarray(answers, dtype=bool)


def _tied_pairs(rng: np.random.Generator, count: int) -> RangePairs:
    """2D pairs whose range is on, or within 1e-12 relative of, a tie (all consistent-ish)."""
    c = rng.uniform(-20.0, 20.0, (count, 2))
    h = np.exp(rng.uniform(np.log(0.01), np.log(5.0), (count, 2)))
    lo, hi = c - h, c + h
    p = c + rng.normal(size=(count, 2)) * 10.0
    d_min, d_max = distance_bounds(p, lo, hi)
    rel = np.where(rng.random(count) < 0.5, 0.0, 10.0 ** rng.uniform(-17.0, -12.0, count))
    r = np.where(rng.random(count) < 0.5, d_min * (1.0 + rel), d_max * (1.0 - rel))
    theta = np.column_stack([p, r])
    inconsistent = (r < d_min) | (r > d_max)
    tie = np.zeros(count)
    return RangePairs(2, lo, hi, theta, inconsistent, tie)


def _scaled(pairs: RangePairs, exponent: int) -> RangePairs:
    s = 2.0**exponent
    return replace(pairs, lo=pairs.lo * s, hi=pairs.hi * s, theta=pairs.theta * s)


def _verified(registry: Registry, backend: str, pairs: RangePairs) -> np.ndarray:
    """Indices of the pairs whose certificate from ``backend`` passes margin verification."""
    family = range_family(2).template
    data = normalised_pairs(range_family(2), pairs)
    decisions = registry.backends.get(backend).factory(family, {}).decide(data.problems)
    k = np.flatnonzero(decisions.status == Status.INCONSISTENT)
    ok = verify_batch(
        family.constraints[0],
        pairs.theta[k],
        pairs.lo[k],
        pairs.hi[k],
        data.sign[k],
        decisions.sigma[k],
        decisions.eps[k],
    )
    return k[ok]


@pytest.mark.parametrize("backend", ["separable", "batched"])
@pytest.mark.parametrize("exponent", SCALES)
def test_no_false_prune_on_tiny_tied_data(registry: Registry, backend: str, exponent: int) -> None:
    pairs = _scaled(_tied_pairs(np.random.default_rng(1), 20_000), exponent)
    verified = _verified(registry, backend, pairs)
    consistent = _exact_consistent(pairs.lo[verified], pairs.hi[verified], pairs.theta[verified])
    assert not consistent.any(), f"{consistent.sum()} false prunes at 2^{exponent}"


@pytest.mark.parametrize("backend", ["separable", "batched"])
@pytest.mark.parametrize("exponent", [-300, -500, 0, 200])
def test_verdicts_do_not_depend_on_the_units(
    registry: Registry, backend: str, exponent: int
) -> None:
    """Pairs away from ties are all certified at 2^e as at 2^0 (and nothing else is)."""
    pairs = random_range_pairs(np.random.default_rng(5), 2, 5_000)
    verified = _verified(registry, backend, _scaled(pairs, exponent))
    expected = np.flatnonzero(pairs.inconsistent)
    assert not np.setdiff1d(verified, expected).size
    assert verified.size >= 0.999 * expected.size


def test_huge_values_are_refused_not_searched() -> None:
    robots = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    beacon = np.array([3.0, 4.0])
    ranges = np.linalg.norm(robots - beacon, axis=1)
    box = ([-20.0, -20.0], [20.0, 20.0])
    family = range_family(2)
    ok = sosbox.search(family, np.column_stack([robots, ranges]), box, min_size=0.5)
    assert ok.contains(beacon, 0.0)
    huge = np.column_stack([robots, ranges * 1e155])
    with pytest.raises(DataError, match="too large for double precision"):
        sosbox.search(family, huge, box, min_size=0.5)
    with pytest.raises(DataError, match="measurement 0"):
        sosbox.search(family, np.column_stack([robots, ranges]), ([-1e160] * 2, [1e160] * 2))


def test_huge_error_bound_is_refused(bounded_range2d: sosbox.ConstraintFamily) -> None:
    theta = np.array([[0.0, 0.0, 5.0, 1e308], [10.0, 0.0, 8.0, 1e308]])
    with pytest.raises(DataError, match="too large for double precision"):
        sosbox.search(bounded_range2d, theta, ([-20.0, -20.0], [20.0, 20.0]), min_size=0.5)
