"""The unit of the data changes nothing: a search at unit 2^k is the search at unit 1, times 2^k.

Power-of-two scaling is exact in floating point and the geometry does not
depend on the unit, so the leaves, the counters and every verdict must be
bit-identical up to the factor, from tiny units (2^-200: a min size of
1e-125 m^2) to huge ones (2^300), where the verifier's underflow bound used to
overflow and reject every certificate.  A resolution below the floating-point
grid of the box is impossible at any unit and refused before the search.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from core_helpers import RangePairs, random_range_pairs
from suite_support import normalised_pairs, range_family
from test_scale import _exact_consistent, _tied_pairs

import sosbox
from sosbox.core.certificate import verify_batch
from sosbox.core.decisions import Status
from sosbox.engine.resolution import RESOLUTION_ULPS, check_resolution, finest_widths
from sosbox.errors import ConfigError
from sosbox.plugins.manager import Registry

ANGLES = np.linspace(0, 2 * np.pi, 24, endpoint=False)
ROBOTS = 10 * np.column_stack([np.cos(ANGLES), np.sin(ANGLES)])
BEACON = np.array([3.1, -2.3])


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
@pytest.mark.parametrize("exponent", [256, 300, 400])
def test_huge_units_certify_what_unit_one_certifies(
    registry: Registry, backend: str, exponent: int
) -> None:
    pairs = random_range_pairs(np.random.default_rng(5), 2, 3_000)
    at_one = _verified(registry, backend, pairs)
    assert at_one.size >= 0.999 * np.count_nonzero(pairs.inconsistent)
    huge = _scaled(pairs, exponent)
    verified = _verified(registry, backend, huge)
    np.testing.assert_array_equal(verified, at_one)
    assert not _exact_consistent(huge.lo[verified], huge.hi[verified], huge.theta[verified]).any()


@pytest.mark.parametrize("backend", ["separable", "batched"])
@pytest.mark.parametrize("exponent", [300, 400])
def test_huge_units_prune_no_consistent_pair(
    registry: Registry, backend: str, exponent: int
) -> None:
    """Pairs on or within 1e-12 relative of a tie: every verified one is inconsistent (rational)."""
    pairs = _scaled(_tied_pairs(np.random.default_rng(1), 10_000), exponent)
    verified = _verified(registry, backend, pairs)
    consistent = _exact_consistent(pairs.lo[verified], pairs.hi[verified], pairs.theta[verified])
    assert not consistent.any(), f"{consistent.sum()} false prunes at 2^{exponent}"


def _search(exponent: int, min_size: float = 1e-4, **settings: object) -> sosbox.SearchResult:
    s = 2.0**exponent
    theta = np.column_stack([ROBOTS * s, np.linalg.norm(ROBOTS - BEACON, axis=1) * s])
    box = ([-20 * s, -20 * s], [20 * s, 20 * s])
    return sosbox.search(range_family(2), theta, box, min_size=min_size * s * s, **settings)


@pytest.mark.parametrize("exponent", [-200, 280])
def test_a_search_at_another_unit_is_bit_identical(exponent: int) -> None:
    one, other = _search(0), _search(exponent, max_boxes=5_000)
    s = 2.0**exponent
    assert other.stop_reason == one.stop_reason == "exhausted"
    np.testing.assert_array_equal(other.leaves_lo, one.leaves_lo * s)
    np.testing.assert_array_equal(other.leaves_hi, one.leaves_hi * s)
    np.testing.assert_array_equal(other.leaf_kinds, one.leaf_kinds)
    assert vars(other.stats) == vars(one.stats)
    assert [c.lo for c in other.clusters] == [tuple(v * s for v in c.lo) for c in one.clusters]


@pytest.mark.parametrize("exponent", [0, -200])
def test_a_min_size_below_the_box_s_resolution_is_refused_at_any_unit(exponent: int) -> None:
    floor = (RESOLUTION_ULPS * np.spacing(40.0)) ** 2  # the box [-20, 20]^2 at unit 1
    with pytest.raises(ConfigError, match=r"^min_size .* is below the floating-point resolution"):
        _search(exponent, min_size=floor / 2)
    assert _search(exponent, min_size=floor * 1e20).complete  # above it: searched


def test_the_finest_widths_are_ulps_of_the_width_or_of_the_corners() -> None:
    lo, hi = np.array([-1.0, 1e6, 0.0]), np.array([1.0, 1e6 + 1.0, 2.0**-600])
    expected = RESOLUTION_ULPS * np.array(
        [np.spacing(2.0), np.spacing(1e6 + 1.0), np.spacing(2.0**-600)]
    )
    np.testing.assert_array_equal(finest_widths(lo, hi), expected)


def test_per_axis_widths_are_checked_and_resolved_axes_are_not() -> None:
    lo, hi = np.array([0.0, 0.0]), np.array([1.0, 1e-30])
    settings = sosbox.Settings(min_width=(None, 1e-20))  # axis 1 is already narrower
    check_resolution(settings, lo, hi)
    fine = sosbox.Settings(min_width=(1e-17, None), min_size=1.0)
    with pytest.raises(ConfigError, match=r"^min_width\[0\] \(axis x\) 1e-17 is below"):
        check_resolution(fine, lo, hi, variables=("x", "y"))


def test_a_box_too_large_for_double_precision_is_left_to_the_scale_check() -> None:
    """Its finest size overflows: the data, not the resolution, is what the search refuses."""
    lo, hi = np.array([-1e200, -1e200]), np.array([1e200, 1e200])
    check_resolution(sosbox.Settings(min_size=0.01), lo, hi)
    theta = np.column_stack([ROBOTS, np.linalg.norm(ROBOTS - BEACON, axis=1)])
    with pytest.raises(sosbox.DataError, match="too large for double precision"):
        sosbox.search(range_family(2), theta, (lo, hi), min_size=0.01)
