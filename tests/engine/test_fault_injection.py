"""Faulty backends: exceptions, hangs, malformed answers, forged certificates, lies.

A backend is never trusted.  Whatever it does, nothing geometrically consistent
is pruned: the expectations below come from the geometry of range
measurements (plain numpy), never from sosbox.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
import sympy
from core_helpers import range_parameters, ranges
from numpy.typing import NDArray
from suite_support import bounded_range_family, range_family

import sosbox
from sosbox import BackendError, QuadraticConstraint, Settings
from sosbox.backends.batched import BatchedBackend
from sosbox.core.decisions import Decisions, Status
from sosbox.core.template import FamilyTemplate
from sosbox.engine.result import SearchResult
from sosbox.engine.search import branch_and_prune
from sosbox.plugins import manager

FloatArray = NDArray[np.float64]

TRUTH = np.array([0.7, -0.4])
ROBOTS = TRUTH + np.array([[3.1, 0.4], [-2.2, 2.9], [-0.6, -3.5], [4.0, 4.4], [-4.1, -1.2]])
BOX = ([-4.0, -4.0], [4.0, 4.0])
BOX_AREA = 64.0
BAND = 0.3  # half-width of the bounded-range intervals


# --------------------------------------------------------------------------
# Ground truth (plain numpy).


def _range_theta() -> FloatArray:
    return range_parameters(ROBOTS, ranges(TRUTH, ROBOTS))


def _band_theta(outlier: bool = False) -> FloatArray:
    r = ranges(TRUTH, ROBOTS)
    if outlier:
        r[0] += 2.0
    return np.column_stack([ROBOTS, r, np.full(len(r), BAND)])


def _band_consistent_points(theta: FloatArray, budget: int, count: int = 161) -> FloatArray:
    """Grid points of BOX violating at most ``budget`` of the interval measurements."""
    axis = np.linspace(BOX[0][0], BOX[1][0], count)
    points = np.stack(np.meshgrid(axis, axis), axis=-1).reshape(-1, 2)
    d = np.linalg.norm(points[:, None, :] - theta[None, :, :2], axis=-1)
    r, e = theta[:, 2], theta[:, 3]
    violated = ((d < r - e) | (d > r + e)).sum(axis=1)
    return np.asarray(points[violated <= budget], dtype=np.float64)


def _uncovered(result: SearchResult, points: FloatArray, tol: float = 1e-9) -> FloatArray:
    lo, hi = result.leaves_lo, result.leaves_hi
    inside = np.all((lo[None] - tol <= points[:, None]) & (points[:, None] <= hi[None] + tol), -1)
    return np.asarray(points[~inside.any(axis=1)], dtype=np.float64)


def _leaf_area(result: SearchResult) -> float:
    return float(np.prod(result.leaves_hi - result.leaves_lo, axis=1).sum())


def _assert_nothing_pruned(result: SearchResult) -> None:
    assert result.stop_reason == "exhausted"
    assert result.stats.certificates == 0
    assert _leaf_area(result) == pytest.approx(BOX_AREA, rel=1e-12)


# --------------------------------------------------------------------------
# Faulty backends.


class Raising:
    name = "raising"

    def __init__(self, exc: BaseException) -> None:
        self.exc = exc
        self.calls = 0

    def decide(self, problems: FloatArray) -> Decisions:
        self.calls += 1
        raise self.exc


class Returning:
    """Answers every batch with ``make(K, n)``."""

    name = "returning"

    def __init__(self, make: Callable[[int, int], Any], n: int = 2) -> None:
        self.make, self.n = make, n

    def decide(self, problems: FloatArray) -> Any:
        return self.make(problems.shape[0], self.n)


class Forging:
    """Claims every problem certified, with multipliers from ``forge(rng, K, n)``."""

    name = "forging"

    def __init__(self, forge: Callable[[np.random.Generator, int, int], tuple[Any, Any]]) -> None:
        self.forge = forge
        self.rng = np.random.default_rng(12)
        self.claims = 0

    def decide(self, problems: FloatArray) -> Decisions:
        K, n = problems.shape[0], problems.shape[1] - 1
        sigma, eps = self.forge(self.rng, K, n)
        self.claims += K
        return Decisions(np.full(K, int(Status.INCONSISTENT), dtype=np.int8), sigma, eps)


class InsideLiar:
    """Honest certificates, but every other answer turned into an (unprovable) claim.

    The claims come with ``eps = 0``, so verification refuses them for
    inconsistency tests; for inside tests (which the engine takes on trust)
    they are wrong "holds on the whole box" proofs.
    """

    name = "inside-liar"

    def __init__(self, n: int) -> None:
        self.honest = BatchedBackend(n)
        self.lies = 0

    def decide(self, problems: FloatArray) -> Decisions:
        d = self.honest.decide(problems)
        lie = d.status != Status.INCONSISTENT
        self.lies += int(lie.sum())
        d.status[lie] = Status.INCONSISTENT
        d.sigma[lie], d.eps[lie] = 0.0, 0.0
        return d


class Sleeping:
    """Hangs for ``seconds`` (or until released) on every call."""

    name = "sleeping"

    def __init__(self, seconds: float = 30.0) -> None:
        self.seconds = seconds
        self.release = threading.Event()
        self.calls = 0

    def decide(self, problems: FloatArray) -> Decisions:
        self.calls += 1
        self.release.wait(self.seconds)
        return Decisions.empty(problems.shape[0], problems.shape[1] - 1)


@pytest.fixture
def sleeping() -> Iterator[Sleeping]:
    backend = Sleeping()
    yield backend
    backend.release.set()  # let the abandoned worker thread end


def _search(family: Any, theta: FloatArray, backend: Any, **settings: Any) -> SearchResult:
    """branch_and_prune with the built-in quad and offset splits."""
    registry = manager.get_registry()
    template = family if isinstance(family, FamilyTemplate) else family.template
    return branch_and_prune(
        template,
        theta,
        sosbox.Box.from_bounds(*BOX),
        backend,
        registry.splits.get("quad"),
        registry.splits.get("offset"),
        Settings(**{"min_size": 0.05, **settings}),
    )


# --------------------------------------------------------------------------
# Exceptions.

EXCEPTIONS = [
    RuntimeError("solver exploded"),
    ZeroDivisionError("float division by zero"),
    MemoryError(),
    TypeError("unsupported operand"),
    BackendError("licence expired"),
]


@pytest.mark.parametrize("exc", EXCEPTIONS, ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("time_budget", [None, 60.0])
def test_a_raising_backend_stops_with_one_line_naming_it(
    exc: Exception, time_budget: float | None
) -> None:
    with pytest.raises(BackendError) as info:
        _search(range_family(2), _range_theta(), Raising(exc), time_budget=time_budget)
    message = str(info.value)
    assert type(info.value) is BackendError
    assert "\n" not in message
    assert message.startswith("backend 'raising' failed: ")
    assert type(exc).__name__ in message and str(exc) in message


@pytest.mark.parametrize("exc", EXCEPTIONS, ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("time_budget", [None, 60.0])
def test_a_raising_backend_under_undecided_prunes_nothing(
    exc: Exception, time_budget: float | None
) -> None:
    backend = Raising(exc)
    result = _search(
        range_family(2),
        _range_theta(),
        backend,
        on_backend_error="undecided",
        time_budget=time_budget,
    )
    _assert_nothing_pruned(result)
    assert backend.calls > 0
    assert result.stats.solver_errors == result.stats.solves > 0


@pytest.mark.parametrize("time_budget", [None, 60.0])
@pytest.mark.parametrize("mode", ["stop", "undecided"])
def test_keyboard_interrupt_propagates(time_budget: float | None, mode: str) -> None:
    with pytest.raises(KeyboardInterrupt):
        _search(
            range_family(2),
            _range_theta(),
            Raising(KeyboardInterrupt()),
            on_backend_error=mode,
            time_budget=time_budget,
        )


# --------------------------------------------------------------------------
# Malformed answers.


def _status(K: int, value: int = -1) -> NDArray[np.int8]:
    return np.full(K, value, dtype=np.int8)


MALFORMED: dict[str, Callable[[int, int], Any]] = {
    "none": lambda K, n: None,
    "short status": lambda K, n: Decisions(_status(K - 1), np.zeros((K, n)), np.zeros(K)),
    "sigma transposed": lambda K, n: Decisions(_status(K), np.zeros((n, K + 1)), np.zeros(K)),
    "eps 2d": lambda K, n: Decisions(_status(K), np.zeros((K, n)), np.zeros((K, 1))),
    "float status": lambda K, n: Decisions(
        np.ones(K),  # type: ignore[arg-type]
        np.ones((K, n)),
        np.ones(K),
    ),
    "bool status": lambda K, n: Decisions(
        np.ones(K, dtype=bool),
        np.ones((K, n)),
        np.ones(K),
    ),
    "status 2": lambda K, n: Decisions(_status(K, value=2), np.ones((K, n)), np.ones(K)),
    "object sigma": lambda K, n: Decisions(
        _status(K, value=1), np.full((K, n), 1.0, dtype=object), np.ones(K)
    ),
    "complex eps": lambda K, n: Decisions(
        _status(K, value=1), np.ones((K, n)), np.full(K, 1.0 + 0.0j)
    ),
    "string sigma": lambda K, n: Decisions(_status(K, value=1), np.full((K, n), "1"), np.ones(K)),
    "ragged lists": lambda K, n: type(
        "Answer", (), {"status": [1] * K, "sigma": [[1.0]] * (K - 1) + [[1.0] * (n + 1)], "eps": 1}
    )(),
}


@pytest.mark.parametrize("kind", list(MALFORMED))
def test_a_malformed_answer_stops_with_one_line(kind: str) -> None:
    with pytest.raises(BackendError) as info:
        _search(range_family(2), _range_theta(), Returning(MALFORMED[kind]))
    message = str(info.value)
    assert message.startswith("backend 'returning' returned ") and "\n" not in message


@pytest.mark.parametrize("kind", list(MALFORMED))
def test_a_malformed_answer_under_undecided_prunes_nothing(kind: str) -> None:
    result = _search(
        range_family(2), _range_theta(), Returning(MALFORMED[kind]), on_backend_error="undecided"
    )
    _assert_nothing_pruned(result)
    assert result.stats.solver_errors == result.stats.solves > 0


def test_real_answers_of_other_numeric_dtypes_are_accepted() -> None:
    """Integer multipliers and int64 statuses are numbers, not a malformed answer."""

    def answer(K: int, n: int) -> Decisions:
        return Decisions(
            np.zeros(K, dtype=np.int64),
            np.zeros((K, n), dtype=np.int32),
            np.zeros(K, dtype=np.float32),
        )

    _assert_nothing_pruned(_search(range_family(2), _range_theta(), Returning(answer)))


# --------------------------------------------------------------------------
# Forged certificates.

FORGERIES: dict[str, Callable[[np.random.Generator, int, int], tuple[Any, Any]]] = {
    "nan": lambda rng, K, n: (np.full((K, n), np.nan), np.full(K, np.nan)),
    "inf sigma": lambda rng, K, n: (np.full((K, n), np.inf), np.ones(K)),
    "inf eps": lambda rng, K, n: (np.zeros((K, n)), np.full(K, np.inf)),
    "huge": lambda rng, K, n: (np.full((K, n), 1e300), np.full(K, 1e300)),
    "max float": lambda rng, K, n: (np.full((K, n), 1.7e308), np.full(K, 1.7e308)),
    "negative sigma": lambda rng, K, n: (np.full((K, n), -1e3), np.ones(K)),
    "zero eps": lambda rng, K, n: (np.ones((K, n)), np.zeros(K)),
    "negative eps": lambda rng, K, n: (np.ones((K, n)), np.full(K, -1.0)),
}


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("verify", ["margin", "exact"])
@pytest.mark.parametrize("kind", list(FORGERIES))
def test_impossible_certificates_are_all_rejected(kind: str, verify: str) -> None:
    """None of these can prove positivity: each claim is refused and nothing is pruned."""
    backend = Forging(FORGERIES[kind])
    # Exact arithmetic on 1e300 multipliers is slow: fewer, larger leaves.
    min_size = 0.05 if verify == "margin" else 1.0
    result = _search(range_family(2), _range_theta(), backend, verify=verify, min_size=min_size)
    _assert_nothing_pruned(result)
    assert result.stats.certificates_rejected == backend.claims == result.stats.solves > 0


@pytest.mark.parametrize("outlier", [False, True])
@pytest.mark.parametrize("scale", [1e-3, 1.0, 30.0])
def test_random_forged_certificates_never_prune_a_consistent_point(
    outlier: bool, scale: float
) -> None:
    """Claims on every problem (inconsistency and inside tests) with random multipliers."""
    theta = _band_theta(outlier)
    fraction = 0.2 if outlier else 0.0  # budget 1 of 5 with the outlier

    def forge(rng: np.random.Generator, K: int, n: int) -> tuple[FloatArray, FloatArray]:
        return rng.uniform(0.0, scale, (K, n)), rng.uniform(0.0, scale, K)

    backend = Forging(forge)
    result = _search(
        bounded_range_family(), theta, backend, min_size=0.01, outlier_fraction=fraction
    )
    points = _band_consistent_points(theta, budget=result.outliers_tolerated)
    assert points.shape[0] > 20
    assert _uncovered(result, points).shape[0] == 0
    assert result.contains(TRUTH)
    assert result.stats.certificates_rejected > 0 and backend.claims > 0


def test_wrong_inside_proofs_only_cost_work() -> None:
    """Inside proofs are taken on trust: wrong ones keep boxes, they never prune.

    The first measurement's inner disk (radius 0.5 around ``hole``) fits
    between the corners and centre of a box inside its outer disk: the box
    passes the sample test for "holds everywhere" and the liar confirms it.
    """
    hole = np.array([1.2, 2.9])
    theta = np.array([[*hole, 3.0, 2.5], [2.5, 2.5, 1.5, 1.0]])
    family = bounded_range_family()
    honest = _search(family, theta, BatchedBackend(2))
    liar = InsideLiar(2)
    lying = _search(family, theta, liar)
    points = _band_consistent_points(theta, budget=0)
    assert points.shape[0] > 1000
    assert _uncovered(honest, points).shape[0] == 0
    assert _uncovered(lying, points).shape[0] == 0
    # Lies on inconsistency tests are rejected; the others became inside proofs.
    rejected = lying.stats.certificates_rejected - honest.stats.certificates_rejected
    assert liar.lies > rejected >= 0
    # They cost pruning: the hole (inconsistent) is kept, and no area is lost.
    assert not honest.contains(hole) and lying.contains(hole)
    assert _leaf_area(lying) > _leaf_area(honest)


# --------------------------------------------------------------------------
# Hangs and the deadline.


@pytest.mark.parametrize("mode", ["stop", "undecided"])
def test_a_hanging_backend_is_abandoned_at_the_time_budget(sleeping: Sleeping, mode: str) -> None:
    started = time.perf_counter()
    result = _search(
        range_family(2), _range_theta(), sleeping, time_budget=0.5, on_backend_error=mode
    )
    elapsed = time.perf_counter() - started
    assert elapsed < 3.0
    assert sleeping.calls == 1
    assert result.stop_reason == "time_budget"
    assert set(result.leaf_kinds.tolist()) == {2}  # unfinished: the root box
    assert result.contains(TRUTH)


def _bilinear() -> QuadraticConstraint:
    x, y, px, py, a = sympy.symbols("x y px py a")
    return QuadraticConstraint("fi-bilinear", (x, y), (px, py, a), (x - px) * (y - py) - a)


def test_a_hanging_fallback_of_a_built_in_backend_is_abandoned_too(sleeping: Sleeping) -> None:
    family = _bilinear()
    assert not family.template.separable  # so batched leaves problems to its fallback
    a = (TRUTH[0] - ROBOTS[:, 0]) * (TRUTH[1] - ROBOTS[:, 1])
    theta = np.column_stack([ROBOTS, a])
    backend = BatchedBackend(2, max_iter=0, fallback=sleeping)
    started = time.perf_counter()
    result = _search(family, theta, backend, time_budget=0.5)
    assert time.perf_counter() - started < 3.0
    assert sleeping.calls == 1 and result.stop_reason == "time_budget"
    assert result.contains(TRUTH)


def test_a_huge_time_budget_is_just_no_limit() -> None:
    """Thread waits have a platform maximum; a budget beyond it must not overflow."""
    result = _search(range_family(2), _range_theta(), BatchedBackend(2), time_budget=1e300)
    assert result.stop_reason == "exhausted" and result.contains(TRUTH)


def test_the_worker_thread_ends_with_the_search() -> None:
    result = _search(range_family(2), _range_theta(), BatchedBackend(2), time_budget=60.0)
    assert result.stop_reason == "exhausted" and result.contains(TRUTH)
    deadline = time.perf_counter() + 2.0
    while any(t.name == "sosbox-backend" for t in threading.enumerate()):
        assert time.perf_counter() < deadline, "the backend worker thread outlived the search"
        time.sleep(0.01)


# --------------------------------------------------------------------------
# batched's fallback is checked like any backend.


def _undecided_problems() -> FloatArray:
    """Problems batched with ``max_iter=0`` leaves undecided (cross terms)."""
    rng = np.random.default_rng(3)
    A = rng.standard_normal((20, 3, 3))
    return np.asarray(0.5 * (A + A.transpose(0, 2, 1)), dtype=np.float64)


@pytest.mark.parametrize("kind", ["float status", "object sigma", "complex eps", "short status"])
def test_batched_checks_its_fallback(kind: str) -> None:
    fallback = Returning(MALFORMED[kind])
    with pytest.raises(BackendError) as info:
        BatchedBackend(2, max_iter=0, fallback=fallback).decide(_undecided_problems())
    assert str(info.value).startswith("backend 'batched': fallback backend 'returning' returned")


def test_batched_names_a_raising_fallback() -> None:
    fallback = Raising(ZeroDivisionError("float division by zero"))
    with pytest.raises(BackendError) as info:
        BatchedBackend(2, max_iter=0, fallback=fallback).decide(_undecided_problems())
    assert str(info.value) == (
        "backend 'batched': fallback backend 'raising' failed: "
        "ZeroDivisionError: float division by zero"
    )
    with pytest.raises(KeyboardInterrupt):
        BatchedBackend(2, max_iter=0, fallback=Raising(KeyboardInterrupt())).decide(
            _undecided_problems()
        )


def test_batched_keeps_a_good_fallback_answer() -> None:
    def certified(K: int, n: int) -> Decisions:
        return Decisions(
            np.ones(K, dtype=np.int64),
            np.arange(K * n, dtype=np.int32).reshape(K, n),  # type: ignore[arg-type]
            np.full(K, 0.5),
        )

    problems = _undecided_problems()
    d = BatchedBackend(2, max_iter=0, fallback=Returning(certified)).decide(problems)
    alone = BatchedBackend(2, max_iter=0).decide(problems)
    sent = np.flatnonzero(alone.status == Status.UNDECIDED)
    assert sent.size > 0
    assert d.status.dtype == np.int8 and d.sigma.dtype == np.float64
    assert np.all(d.status[sent] == Status.INCONSISTENT)
    assert np.array_equal(d.sigma[sent], np.arange(sent.size * 2).reshape(-1, 2))
