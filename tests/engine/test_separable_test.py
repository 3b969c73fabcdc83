"""The fused separable pair test against the general pipeline it replaces.

:class:`~sosbox.engine.separable_test.SeparablePairTest` computes the arrowhead
entries of ``P_u`` directly, decides by the closed form and verifies with
:func:`~sosbox.core.certificate.verify_arrowhead`.  Checked here against the
general path (``normalise``, sample signs, the ``separable`` backend through
``decide``, :func:`~sosbox.core.certificate.verify_batch` with a full Cholesky):
same verdicts pair by pair and search by search, the arrowhead Cholesky
against the general one, and the choice of path.  Near-tie soundness at
every scale is in ``test_near_ties.py`` and ``test_scale.py``, whose pipelines
now run the fused test.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import sympy
from core_helpers import random_range_pairs
from numpy.typing import NDArray
from suite_support import bounded_range_family, range_family

import sosbox
from sosbox.backends.separable import SeparableBackend
from sosbox.core.box import Box
from sosbox.core.certificate import (
    Arrowhead,
    arrowhead_cholesky_succeeds,
    cholesky_succeeds,
    verify_arrowhead,
    verify_batch,
)
from sosbox.core.closed_form import separable_certificates
from sosbox.core.decisions import Decisions
from sosbox.core.normal_form import normalise, transform_abs
from sosbox.core.settings import Settings
from sosbox.core.template import FamilyTemplate
from sosbox.engine.context import SearchContext
from sosbox.engine.pair_test import PairTest
from sosbox.engine.result import SearchResult, SearchStats
from sosbox.engine.search import branch_and_prune
from sosbox.engine.separable_test import SeparablePairTest
from sosbox.splitting.strategies import BUILTIN_STRATEGIES, SplitStrategy

FloatArray = NDArray[np.float64]


class PlainSeparable:
    """The ``separable`` backend without ``closed_form``: the engine sends it problems."""

    name = "separable"

    def __init__(self) -> None:
        self._inner = SeparableBackend()

    def decide(self, problems: FloatArray) -> Decisions:
        return self._inner.decide(problems)


def _bounded_template() -> FamilyTemplate:
    return bounded_range_family().template


def _templates() -> dict[str, FamilyTemplate]:
    return {
        "range2d": range_family(2).template,
        "range3d": range_family(3).template,
        "bounded2d": _bounded_template(),
    }


def _pairs(name: str, seed: int, count: int = 4000) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Boxes and measurement parameters of ``count`` clear pairs (far from ties)."""
    dim = 3 if name == "range3d" else 2
    pairs = random_range_pairs(np.random.default_rng(seed), dim, count)
    theta = pairs.theta
    if name == "bounded2d":
        e = np.random.default_rng(seed + 1).uniform(0.0, 2.0, count)
        theta = np.column_stack([theta, e])
    return pairs.lo, pairs.hi, theta


@pytest.mark.parametrize("name", ["range2d", "range3d", "bounded2d"])
def test_fused_verdicts_equal_the_general_pipeline(name: str) -> None:
    family = _templates()[name]
    lo, hi, theta = _pairs(name, seed=11)
    meas = np.arange(theta.shape[0])
    fused_stats, plain_stats = SearchStats(), SearchStats()
    fused = SeparablePairTest(family, theta, fused_stats)(lo, hi, meas)
    plain = PairTest(family, theta, PlainSeparable().decide, "margin", plain_stats)(lo, hi, meas)
    assert np.array_equal(fused[0], plain[0]) and np.array_equal(fused[1], plain[1])
    assert fused[0].sum() > 0.2 * meas.size  # not vacuous
    if name == "bounded2d":
        assert fused[1].sum() > 0
    assert fused_stats.certificates == plain_stats.certificates == int(fused[0].sum())
    assert fused_stats.tests == plain_stats.tests == meas.size
    assert fused_stats.decided_by_samples == 0


def _strategy(name: str) -> SplitStrategy:
    return next(s for s in BUILTIN_STRATEGIES if s.name == name)


def _search(family: FamilyTemplate, theta: FloatArray, backend: Any, **kw: Any) -> SearchResult:
    settings = Settings(**kw)
    split, fallback = _strategy(settings.split), _strategy("offset")
    box = Box.from_bounds([-12.0, -12.0], [12.0, 12.0])
    return branch_and_prune(family, theta, box, backend, split, fallback, settings)


def _bounded_instance(seed: int) -> FloatArray:
    rng = np.random.default_rng(seed)
    truth = np.array([1.7, -2.4])
    robots = rng.uniform(-10.0, 10.0, (40, 2))
    r = np.linalg.norm(robots - truth, axis=1) + rng.uniform(-0.3, 0.3, 40)
    r[:5] += rng.uniform(2.0, 6.0, 5)
    return np.column_stack([robots, r, np.full(40, 0.4)])


@pytest.mark.parametrize(
    "settings",
    [
        {"min_size": 1e-3, "outlier_fraction": 0.15},
        {"min_size": 1e-3, "outlier_fraction": 0.15, "inner_boxes": False},
        {"min_size": 1e-4, "outlier_fraction": 0.15, "split": "bisect-longest"},
    ],
)
def test_a_fused_search_equals_the_general_one(settings: dict[str, Any]) -> None:
    family = _bounded_template()
    theta = _bounded_instance(seed=5)
    fused = _search(family, theta, SeparableBackend(), **settings)
    plain = _search(family, theta, PlainSeparable(), **settings)
    for field in ("leaves_lo", "leaves_hi", "leaf_outliers", "leaf_kinds"):
        assert np.array_equal(getattr(fused, field), getattr(plain, field)), field
    assert fused.clusters == plain.clusters and fused.n_leaves > 10
    assert fused.stats.certificates == plain.stats.certificates
    assert fused.stats.boxes_evaluated == plain.stats.boxes_evaluated
    assert fused.contains([1.7, -2.4])


def test_the_engine_fuses_only_the_closed_form_with_margin_verification() -> None:
    theta = _bounded_instance(seed=1)
    bounded, exact = _bounded_template(), range_family(2).template
    cases = [
        (bounded, SeparableBackend(), "margin", SeparablePairTest),
        (bounded, SeparableBackend(), "exact", PairTest),
        (bounded, PlainSeparable(), "margin", PairTest),
        (exact, SeparableBackend(), "margin", SeparablePairTest),
    ]
    for family, backend, verify, expected in cases:
        params = theta if family is bounded else theta[:, :3]
        ctx = SearchContext(family, params, backend, Settings(verify=verify))
        try:
            assert type(ctx.test_pairs) is expected
        finally:
            ctx.close()
    # The public API picks the fused path through ``auto`` too.
    result = sosbox.search(range_family(2), theta[:, :3], ([-12, -12], [12, 12]), min_size=0.5)
    assert result.backend_info["chosen"] == "separable" and result.stats.decided_by_samples == 0


def test_a_non_separable_family_is_refused() -> None:
    x, y, p, r = sympy.symbols("x y p r")
    family = sosbox.QuadraticConstraint("cross", (x, y), (p, r), r - x * y - p, kind="ge")
    with pytest.raises(ValueError, match="not separable"):
        SeparablePairTest(family.template, np.zeros((1, 2)), SearchStats())


def _random_arrowheads(rng: np.random.Generator, K: int, n: int) -> Arrowhead:
    diag = rng.uniform(-0.2, 2.0, (K, n))
    col = rng.normal(size=(K, n))
    corner = rng.uniform(-1.0, 3.0 * n, K)
    return Arrowhead(diag, col, corner)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_the_arrowhead_cholesky_is_the_general_one(n: int) -> None:
    G = _random_arrowheads(np.random.default_rng(n), 5000, n)
    ours, general = arrowhead_cholesky_succeeds(G), cholesky_succeeds(G.full())
    assert np.array_equal(ours, general)
    assert 0.1 < ours.mean() < 0.9  # both outcomes occur


@pytest.mark.parametrize("name", ["range2d", "range3d", "bounded2d"])
def test_arrowhead_verification_agrees_with_the_full_one(name: str) -> None:
    """Closed-form certificates, intact and with ``eps`` pushed past the slack."""
    family = _templates()[name]
    lo, hi, theta = _pairs(name, seed=23)
    constraint = family.constraints[-1]
    P_u = normalise(constraint.gram(theta), lo, hi)
    n = lo.shape[1]
    idx = np.arange(n)
    for sign in (1.0, -1.0):
        P = sign * P_u
        certified, sigma, eps = separable_certificates(P[:, idx, idx], P[:, idx, n], P[:, n, n])
        rows = np.flatnonzero(certified)
        assert rows.size > 100
        for factor in (1.0, 3.0, 4.5):  # 4 * eps is the whole slack: beyond it, no certificate
            e = eps[rows] * factor
            s = np.full(rows.size, sign)
            full = verify_batch(constraint, theta[rows], lo[rows], hi[rows], s, sigma[rows], e)
            G = Arrowhead(
                P[rows][:, idx, idx] + sigma[rows],
                P[rows][:, idx, n],
                P[rows][:, n, n] - (e + sigma[rows].sum(axis=-1)),
            )
            M = _transform_abs_arrowhead(constraint.gram_abs(theta[rows]), lo[rows], hi[rows], n)
            ours = verify_arrowhead(
                constraint, theta[rows], lo[rows], hi[rows], G, M, sigma[rows], e
            )
            assert np.array_equal(ours, full)
            if factor == 1.0:
                assert ours.all()
            if factor == 4.5:
                assert not ours.any()


def _transform_abs_arrowhead(
    F_abs: FloatArray, lo: FloatArray, hi: FloatArray, n: int
) -> Arrowhead:
    M = transform_abs(F_abs, lo, hi)
    idx = np.arange(n)
    assert np.all(M[:, idx[:, None], idx[None, :]][:, ~np.eye(n, dtype=bool)] == 0.0)
    return Arrowhead(M[:, idx, idx], M[:, idx, n], M[:, n, n])
