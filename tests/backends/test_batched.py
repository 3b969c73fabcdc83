"""The ``batched`` backend: known answers, agreement with Clarabel, soundness, chunking."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import suite_support
import sympy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sosbox
from sosbox.api import as_box, split_strategy
from sosbox.backends.auto import make_auto
from sosbox.backends.base import registry_resolver
from sosbox.backends.batched import BatchedBackend, make_batched
from sosbox.backends.clarabel_backend import ClarabelBackend
from sosbox.backends.scs_backend import ScsBackend
from sosbox.backends.separable import SeparableBackend
from sosbox.core.certificate import verify_batch
from sosbox.core.decisions import Decisions, Status
from sosbox.core.normal_form import normalise
from sosbox.core.settings import Settings
from sosbox.core.template import FamilyTemplate
from sosbox.engine.search import branch_and_prune
from sosbox.errors import ConfigError
from sosbox.plugins.manager import get_registry
from sosbox.symbolic.quadratic import QuadraticConstraint

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
TIGHT = {
    "tol_gap_abs": 1e-10,
    "tol_gap_rel": 1e-10,
    "tol_feas": 1e-10,
    "max_iter": 200,
}


#: Fallbacks resolved in the process registry, as a search does.
RESOLVE = registry_resolver(get_registry().backends)


def range_template(dim: int) -> FamilyTemplate:
    return suite_support.range_family(dim).template


def calrange_family() -> FamilyTemplate:
    x, y, s, c, px, py, r = sympy.symbols("x y s c px py r")
    expr = (s * r - c) ** 2 - (x - px) ** 2 - (y - py) ** 2
    return QuadraticConstraint("calrange", (x, y, s, c), (px, py, r), expr, "eq").template


CALRANGE = calrange_family()


def calrange_pairs(rng: np.random.Generator, count: int) -> tuple[FloatArray, ...]:
    """Random calibrated-range (theta, lo, hi) with boxes from tiny to large."""
    beacon = rng.uniform(-20.0, 20.0, (count, 2))
    robot = rng.uniform(-20.0, 20.0, (count, 2))
    s = rng.uniform(0.9, 1.1, count)
    c = rng.uniform(-1.0, 1.0, count)
    r = (np.linalg.norm(beacon - robot, axis=1) + c) / s
    r *= np.where(rng.random(count) < 0.4, rng.uniform(0.5, 1.5, count), 1.0)
    w = np.exp(rng.uniform(np.log(1e-3), np.log(20.0), (count, 2)))
    ws = np.exp(rng.uniform(np.log(1e-4), np.log(0.2), count))
    wc = np.exp(rng.uniform(np.log(1e-3), np.log(2.0), count))
    centre = np.column_stack(
        [beacon + rng.normal(0.0, 1.0, (count, 2)) * w, s + rng.normal(0, 1, count) * ws,
         c + rng.normal(0, 1, count) * wc]
    )  # fmt: skip
    half = np.column_stack([w, ws, wc]) / 2
    theta = np.column_stack([robot, r])
    return theta, centre - half, centre + half


def clarabel_optimum(P: FloatArray) -> FloatArray:
    """Scaled optimum t* per problem (nan where Clarabel fails)."""
    solver = ClarabelBackend(P.shape[-1] - 1, TIGHT)
    out = np.full(P.shape[0], np.nan)
    for k in range(P.shape[0]):
        s = float(np.abs(P[k]).max())
        ok, _, t = solver._solve(P[k] / s)
        if ok:
            out[k] = t
    return out


@pytest.mark.parametrize("dim", [2, 3])
def test_known_answers_range(dim: int) -> None:
    """Inconsistent iff r < d_min or r > d_max (plain geometry), on 12 000 pairs."""
    rng = np.random.default_rng(dim)
    K = 12_000
    robot = rng.uniform(-30.0, 30.0, (K, dim))
    width = np.exp(rng.uniform(np.log(0.01), np.log(20.0), (K, dim)))
    lo = rng.uniform(-30.0, 30.0, (K, dim))
    hi = lo + width
    nearest = np.clip(robot, lo, hi)
    farthest = np.where(np.abs(robot - lo) > np.abs(robot - hi), lo, hi)
    d_min = np.linalg.norm(robot - nearest, axis=1)
    d_max = np.linalg.norm(robot - farthest, axis=1)
    r = rng.uniform(0.0, 1.2, K) * (d_max + 1.0)
    gap = np.minimum(np.abs(r - d_min), np.abs(r - d_max))
    keep = gap > 1e-6 * (1.0 + d_max)
    robot, lo, hi, r, d_min, d_max = (a[keep] for a in (robot, lo, hi, r, d_min, d_max))
    expected = (r < d_min) | (r > d_max)
    family = range_template(dim)
    P = normalise(family.constraints[0].gram(np.column_stack([robot, r])), lo, hi)
    backend = BatchedBackend(dim)
    pos, neg = backend.decide(P), backend.decide(-P)
    inc = (pos.status == Status.INCONSISTENT) | (neg.status == Status.INCONSISTENT)
    assert keep.sum() >= 10_000
    assert not np.any(inc & ~expected), "wrong INCONSISTENT"
    assert np.all(inc == expected)
    for sign, d in ((1.0, pos), (-1.0, neg)):
        assert not np.any(d.status == Status.UNDECIDED)
        rows = np.flatnonzero(d.status == Status.INCONSISTENT)
        ok = verify_batch(
            family.constraints[0],
            np.column_stack([robot, r])[rows],
            lo[rows],
            hi[rows],
            np.full(rows.size, sign),
            d.sigma[rows],
            d.eps[rows],
        )
        assert ok.all()


def test_non_separable_against_clarabel() -> None:
    """Never INCONSISTENT where Clarabel's t* <= -1e-6; agreement where |t*| > 1e-4."""
    rng = np.random.default_rng(7)
    theta, lo, hi = calrange_pairs(rng, 250)
    P = normalise(CALRANGE.constraints[0].gram(theta), lo, hi)
    A = rng.standard_normal((300, 5, 5))
    P_rand = 0.5 * (A + A.transpose(0, 2, 1))
    P_rand[:, 4, 4] += rng.uniform(0.0, 4.0, 300)
    problems = np.concatenate([P, -P, P_rand])
    t_star = clarabel_optimum(problems)
    d = BatchedBackend(4).decide(problems)
    known = np.isfinite(t_star)
    inc = d.status == Status.INCONSISTENT
    assert not np.any(inc & known & (t_star <= -1e-6))
    clear = known & (np.abs(t_star) > 1e-4)
    assert np.all(d.status[clear] != Status.UNDECIDED)
    assert np.all(inc[clear] == (t_star[clear] > 0.0))
    assert 50 < inc.sum() < len(problems) - 50  # both verdicts are exercised


def test_stress_near_ties() -> None:
    """LMIs shifted to t* = +-10^U(-5, -1): decided correctly, none needs the fallback."""
    rng = np.random.default_rng(3)
    A = rng.standard_normal((200, 4, 4))
    P = 0.5 * (A + A.transpose(0, 2, 1))
    t0 = clarabel_optimum(P) * np.abs(P).reshape(200, -1).max(axis=1)
    P, t0 = P[np.isfinite(t0)], t0[np.isfinite(t0)]
    tau = rng.choice([-1.0, 1.0], P.shape[0]) * 10.0 ** rng.uniform(-5.0, -1.0, P.shape[0])
    P = P + (tau - t0)[:, None, None] * np.eye(4)
    d = BatchedBackend(3).decide(P)
    assert np.all(d.status == np.where(tau > 0, Status.INCONSISTENT, Status.NO_CERTIFICATE))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), sign=st.sampled_from([1.0, -1.0]))
def test_every_certificate_verifies(seed: int, sign: float) -> None:
    rng = np.random.default_rng(seed)
    theta, lo, hi = calrange_pairs(rng, 150)
    F = CALRANGE.constraints[0].gram(theta)
    d = BatchedBackend(4, max_iter=int(rng.integers(0, 40))).decide(sign * normalise(F, lo, hi))
    rows = np.flatnonzero(d.status == Status.INCONSISTENT)
    ok = verify_batch(
        CALRANGE.constraints[0],
        theta[rows],
        lo[rows],
        hi[rows],
        np.full(rows.size, sign),
        d.sigma[rows],
        d.eps[rows],
        mode="margin",
        F=F[rows],
    )
    assert ok.all()


class _Undecided:
    name = "undecided"

    def decide(self, problems: FloatArray) -> Decisions:
        return Decisions.empty(problems.shape[0], problems.shape[-1] - 1)


def _calrange_problem() -> tuple[FloatArray, tuple[list[float], list[float]], FloatArray]:
    rng = np.random.default_rng(5)
    truth = np.array([3.3, 2.7, 1.02, 0.3])
    robots = rng.uniform(-10.0, 10.0, (10, 2))
    r = (np.linalg.norm(truth[:2] - robots, axis=1) + truth[3]) / truth[2]
    return np.column_stack([robots, r]), ([0.0, 0.0, 0.9, -1.0], [8.0, 8.0, 1.1, 1.0]), truth


def test_undecided_never_prunes() -> None:
    """A backend that decides nothing prunes nothing: the leaves tile the whole box."""
    params, box, _ = _calrange_problem()
    result = branch_and_prune(
        CALRANGE,
        params,
        as_box(box),
        _Undecided(),
        split_strategy("quad"),
        None,
        Settings(min_size=0.5),
    )
    assert result.stats.certificates == 0
    size = np.prod(np.subtract(box[1], box[0]))
    assert np.isclose(result.leaf_sizes.sum(), size)


@pytest.mark.parametrize("max_iter", [0, 1])
def test_iteration_limit_only_keeps_more(max_iter: int) -> None:
    """With max_iter 0 or 1, every box the exact answer keeps is still kept."""
    params, box, truth = _calrange_problem()
    full = sosbox.search(CALRANGE, params, box, backend="batched", min_size=0.05)
    limited = sosbox.search(
        CALRANGE, params, box, backend="batched", backend_options={"max_iter": max_iter},
        min_size=0.05,
    )  # fmt: skip
    assert full.contains(truth) and limited.contains(truth)
    assert limited.stats.undecided > 0 and full.stats.undecided == 0
    centres = 0.5 * (full.leaves_lo + full.leaves_hi)
    for point in centres:
        assert limited.contains(point)


def test_chunking_is_invisible() -> None:
    rng = np.random.default_rng(11)
    theta, lo, hi = calrange_pairs(rng, 400)
    P = normalise(CALRANGE.constraints[0].gram(theta), lo, hi)
    A = rng.standard_normal((300, 5, 5))
    problems = np.concatenate([P, -P, 0.5 * (A + A.transpose(0, 2, 1))])
    whole = BatchedBackend(4).decide(problems)
    chunked = BatchedBackend(4, chunk_size=37).decide(problems)
    assert np.array_equal(whole.status, chunked.status)
    assert np.array_equal(whole.sigma, chunked.sigma)
    assert np.array_equal(whole.eps, chunked.eps)


def test_degenerate_inputs() -> None:
    P = np.zeros((3, 3, 3))
    P[1, 2, 2] = np.nan
    P[2, 2, 2] = 1.0  # p = 1: certified
    d = BatchedBackend(2).decide(P)
    assert list(d.status) == [Status.NO_CERTIFICATE, Status.UNDECIDED, Status.INCONSISTENT]
    assert BatchedBackend(2).decide(np.zeros((0, 3, 3))).status.size == 0


def test_options_and_fallback() -> None:
    with pytest.raises(ConfigError, match="unknown option"):
        make_batched(CALRANGE, {"bogus": 1})
    with pytest.raises(ConfigError, match="max_iter"):
        make_batched(CALRANGE, {"max_iter": -1})
    with pytest.raises(ConfigError, match="recurse"):
        make_batched(CALRANGE, {"fallback": "batched"})
    with pytest.raises(ConfigError, match="'clarabel' needs a registry"):
        make_batched(CALRANGE, {"fallback": "clarabel"})  # a direct call: no registry
    with pytest.raises(ConfigError, match=r"unknown fallback 'clarabl'; did you mean 'clarabel'\?"):
        make_batched(CALRANGE, {"fallback": "clarabl"}, resolve=RESOLVE)
    backend = make_batched(CALRANGE, {"max_iter": 0, "fallback": "clarabel"}, resolve=RESOLVE)
    rng = np.random.default_rng(2)
    A = rng.standard_normal((20, 5, 5))
    P = 0.5 * (A + A.transpose(0, 2, 1)) + 2.0 * np.eye(5)
    d = backend.decide(P)
    assert backend.fallback_calls > 0
    assert np.all(d.status != Status.UNDECIDED)


def test_auto_chooses() -> None:
    assert isinstance(make_auto(range_template(2), {}), SeparableBackend)
    auto = make_auto(CALRANGE, {}, resolve=RESOLVE)
    assert isinstance(auto, BatchedBackend)
    assert isinstance(auto.fallback, ClarabelBackend)
    assert make_auto(CALRANGE, {"fallback": "none"}).fallback is None  # type: ignore[union-attr]


def test_auto_s_fallbacks_come_from_the_registry() -> None:
    solvers = ", ".join(RESOLVE.solvers())
    assert {"clarabel", "scs", "cvxpy"} <= set(RESOLVE.solvers())
    assert not {"auto", "batched", "separable"} & set(RESOLVE.solvers())
    for family in (range_template(2), CALRANGE):  # checked for separable families too
        with pytest.raises(ConfigError) as error:
            make_auto(family, {"fallback": "mosek"}, resolve=RESOLVE)
        assert str(error.value) == (
            f"backend 'auto': unknown fallback 'mosek'; choose one of {solvers} or 'none'"
        )
    with pytest.raises(ConfigError, match=r"'sc'; did you mean 'scs'\? \(choose one of "):
        make_auto(CALRANGE, {"fallback": "sc"}, resolve=RESOLVE)
    assert isinstance(
        make_auto(CALRANGE, {"fallback": "scs"}, resolve=RESOLVE).fallback, ScsBackend
    )
