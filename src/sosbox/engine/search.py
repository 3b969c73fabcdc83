"""Breadth-first branch and prune over boxes.

A box survives while at most ``b = floor(outlier_fraction * N)`` measurements
are *certified* inconsistent with it.  Survivors larger than ``min_size`` are
split; a survivor none of whose children survive (after the fallback split
too) is kept as a ``dead_end`` leaf, the smallest consistent box along its
branch.

Cheap before expensive:

* a certificate for a box holds for every sub-box, so children inherit their
  parent's certified-inconsistent measurements without a test (fallback
  children also inherit those of primary children that contain them);
* likewise a measurement whose inequality constraints are all proven to hold
  everywhere on a box (``f > 0`` certified) can never be inconsistent with a
  sub-box, and is not tested again below it.  Such "inside" proofs only save
  work: a wrong one could keep a box, never prune it;
* a sign change of ``f`` over the corners and centre of a box proves
  consistency without a solve;
* measurements are tested in growing chunks, so a box whose outlier budget is
  spent stops being tested;
* all (box, measurement) pairs of a chunk go to the backend in one call.

The backend is not trusted: every answer is checked
(:func:`~sosbox.core.decisions.checked_decisions`) and every certificate
verified before it prunes.  A call that raises or returns a malformed answer
stops the search with a :class:`~sosbox.errors.BackendError` or leaves its
pairs undecided (setting ``on_backend_error``); neither prunes anything.  With a
``time_budget``, calls run in a worker thread and are abandoned at the deadline
(see :class:`_BackendCaller`).

When the search has run to the end, small clusters of min-size leaves (at
most ``4^n``, the leaves around a shared corner) whose hull exceeds
``2 * min_size`` are split further, so that a well-determined point gets a box
of at most twice ``min_size``.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from sosbox.backends.base import Backend, backend_failure, backend_label, run_description
from sosbox.core.box import Box, FloatArray, box_sizes
from sosbox.core.certificate import VerifyMode, verify_batch
from sosbox.core.decisions import Decisions, Status, checked_decisions
from sosbox.core.normal_form import normalise, sample_values
from sosbox.core.settings import Settings
from sosbox.core.template import FamilyTemplate
from sosbox.engine.clusters import connected_components
from sosbox.engine.result import LEAF_KINDS, Cluster, SearchResult, SearchStats
from sosbox.errors import BackendError, ConfigError
from sosbox.splitting.strategies import SplitStrategy

BoolArray = NDArray[np.bool_]
StateArray = NDArray[np.int8]
ProgressCallback = Callable[[int, int], None]
#: Groups of leaves: ``(lo, hi, certified outlier counts, leaf kind)``.
Leaves = list[tuple[FloatArray, FloatArray, NDArray[np.int64], int]]

__all__ = ["branch_and_prune"]

_RESOLVED, _DEAD_END, _UNFINISHED = (LEAF_KINDS.index(k) for k in LEAF_KINDS)
_PENDING, _OUT, _IN = np.int8(0), np.int8(1), np.int8(2)
_FIRST_CHUNK = 8
_MAX_PAIRS = 65_536
_ORDER_SEED = 20240601


class _StopSearch(Exception):  # noqa: N818 - a control-flow signal, not an error
    def __init__(self, reason: str) -> None:
        self.reason = reason


@dataclass
class _Job:
    """One ``decide`` call handed to the worker thread."""

    problems: FloatArray
    done: threading.Event = field(default_factory=threading.Event)
    answer: object = None
    error: BaseException | None = None

    def run(self, decide: Callable[[FloatArray], object]) -> None:
        try:
            self.answer = decide(self.problems)
        except BaseException as exc:  # re-raised in the searching thread
            self.error = exc
        finally:
            self.done.set()


class _BackendCaller:
    """Calls ``backend.decide``, within the search's deadline when it has one.

    Without a deadline the call runs in the searching thread.  With one, calls
    run one at a time in a daemon worker thread; if a call has not returned by
    the deadline, :class:`_StopSearch` ends the search (``"time_budget"``) and
    the call is abandoned: Python cannot stop a thread, so it runs on until
    ``decide`` returns, its answer is discarded, and it does not keep the
    process alive.  Exceptions of the call (``KeyboardInterrupt`` included)
    are re-raised in the searching thread.
    """

    def __init__(self, backend: Backend, deadline: float | None) -> None:
        self.decide: Callable[[FloatArray], object] = backend.decide
        self.deadline = deadline
        self._jobs: queue.SimpleQueue[_Job | None] | None = None

    def __call__(self, problems: FloatArray) -> object:
        if self.deadline is None:
            return self.decide(problems)
        remaining = self.deadline - time.perf_counter()
        if remaining <= 0.0:
            raise _StopSearch("time_budget")
        job = _Job(problems)
        self._queue().put(job)
        if not job.done.wait(min(remaining, threading.TIMEOUT_MAX)):
            raise _StopSearch("time_budget")
        if job.error is not None:
            raise job.error
        return job.answer

    def _queue(self) -> queue.SimpleQueue[_Job | None]:
        if self._jobs is None:
            jobs: queue.SimpleQueue[_Job | None] = queue.SimpleQueue()
            worker = threading.Thread(
                target=_work, args=(jobs, self.decide), name="sosbox-backend", daemon=True
            )
            worker.start()
            self._jobs = jobs
        return self._jobs

    def close(self) -> None:
        """Let the worker thread end once its current call (if any) returns."""
        if self._jobs is not None:
            self._jobs.put(None)
            self._jobs = None


def _work(jobs: queue.SimpleQueue[_Job | None], decide: Callable[[FloatArray], object]) -> None:
    while (job := jobs.get()) is not None:
        job.run(decide)


def _solver_errors(backend: object) -> int:
    """The backend's own count of solves that raised (0 when it keeps none)."""
    try:
        return int(getattr(backend, "solver_errors", 0))
    except Exception:
        return 0


@dataclass
class _Frontier:
    lo: FloatArray
    hi: FloatArray
    state: StateArray  # (M, N): _PENDING, _OUT (certified inconsistent) or _IN (holds on box)
    counts: NDArray[np.int64]  # measurements in state _OUT, per box

    def take(self, mask: BoolArray | NDArray[np.int64]) -> _Frontier:
        return _Frontier(self.lo[mask], self.hi[mask], self.state[mask], self.counts[mask])

    def __len__(self) -> int:
        return int(self.lo.shape[0])


class _Search:
    def __init__(
        self,
        family: FamilyTemplate,
        parameters: FloatArray,
        backend: Backend,
        settings: Settings,
    ) -> None:
        self.family = family
        self.theta = parameters
        self.N = parameters.shape[0]
        self.backend = backend
        self.who = backend_label(backend)
        if not callable(getattr(backend, "decide", None)):
            raise BackendError(f"{self.who} has no decide() method")
        self.budget = settings.budget(self.N)
        self.verify: VerifyMode = "exact" if settings.verify == "exact" else "margin"
        self.grams = [c.gram(parameters) for c in family.constraints]
        self.track_inside = all(c.kind == "ge" for c in family.constraints)
        self.stats = SearchStats()
        self.settings = settings
        self.deadline = (
            time.perf_counter() + settings.time_budget if settings.time_budget is not None else None
        )
        self.call = _BackendCaller(backend, self.deadline)
        #: Problems of backend calls that failed (``on_backend_error = "undecided"``).
        self.failed = 0
        order = np.random.default_rng(_ORDER_SEED).permutation(self.N)
        self.chunks: list[NDArray[np.int64]] = []
        start, size = 0, _FIRST_CHUNK
        while start < self.N:
            self.chunks.append(np.sort(order[start : start + size]))
            start += size
            size *= 2

    def check_time(self) -> None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise _StopSearch("time_budget")

    def decide(self, problems: FloatArray) -> Decisions:
        """The backend's checked answer; on a failure, stop or leave every problem undecided."""
        K, n = problems.shape[0], self.family.dim
        try:
            return checked_decisions(self.call(problems), K, n, self.who)
        except _StopSearch:
            raise
        except Exception as exc:
            if self.settings.on_backend_error == "stop":
                raise backend_failure(self.who, exc) from exc
            self.failed += K
            return Decisions.empty(K, n)

    def evaluate(self, lo: FloatArray, hi: FloatArray, state: StateArray) -> _Frontier:
        """Test pending measurements against boxes until each box is decided."""
        self.stats.boxes_evaluated += lo.shape[0]
        self.stats.inherited += int(np.count_nonzero(state))
        counts = np.count_nonzero(state == _OUT, axis=1).astype(np.int64)
        for chunk in self.chunks:
            alive = np.flatnonzero(counts <= self.budget)
            if alive.size == 0:
                break
            todo_box, todo_meas = np.nonzero(state[np.ix_(alive, chunk)] == _PENDING)
            boxes, meas = alive[todo_box], chunk[todo_meas]
            for start in range(0, boxes.size, _MAX_PAIRS):
                b = boxes[start : start + _MAX_PAIRS]
                j = meas[start : start + _MAX_PAIRS]
                out, into = self.test_pairs(lo[b], hi[b], j)
                state[b[out], j[out]] = _OUT
                state[b[into], j[into]] = _IN
                counts += np.bincount(b[out], minlength=counts.size)
                self.check_time()
        return _Frontier(lo, hi, state, counts)

    def test_pairs(
        self, lo: FloatArray, hi: FloatArray, meas: NDArray[np.int64]
    ) -> tuple[BoolArray, BoolArray]:
        """Test measurement ``meas[k]`` against box ``k``.

        Returns ``(inconsistent, inside)``: some constraint is certified
        violated everywhere on the box (verified certificate), or every
        constraint is an inequality proven to hold everywhere on it.
        """
        K = meas.size
        self.stats.tests += K
        inconsistent = np.zeros(K, dtype=bool)
        inside = np.full(K, self.track_inside)
        for constraint, F_all in zip(self.family.constraints, self.grams, strict=True):
            todo = np.flatnonzero(~inconsistent)
            if todo.size == 0:
                break
            F = F_all[meas[todo]]
            P_u = normalise(F, lo[todo], hi[todo])
            values = sample_values(P_u)
            if constraint.kind == "eq":
                positive = np.all(values > 0.0, axis=1)
                out_candidate = positive | np.all(values < 0.0, axis=1)
                sign = np.where(positive, 1.0, -1.0)
                in_candidate = np.zeros(todo.size, dtype=bool)
            else:
                out_candidate = np.all(values < 0.0, axis=1)
                sign = np.full(todo.size, -1.0)
                in_candidate = np.all(values > 0.0, axis=1) & inside[todo]
                inside[todo[~in_candidate]] = False
            self.stats.decided_by_samples += int(todo.size - out_candidate.sum())
            out_idx = np.flatnonzero(out_candidate)
            in_idx = np.flatnonzero(in_candidate)
            if out_idx.size + in_idx.size == 0:
                continue
            problems = np.concatenate([P_u[out_idx] * sign[out_idx, None, None], P_u[in_idx]])
            decisions = self.decide(problems)
            self.stats.solves += problems.shape[0]
            status = decisions.status
            proven_in = status[out_idx.size :] == Status.INCONSISTENT
            inside[todo[in_idx[~proven_in]]] = False
            self.stats.proven_inside += int(proven_in.sum())
            self.stats.undecided += int(np.sum(status[: out_idx.size] == Status.UNDECIDED))
            cand = out_idx
            proposed = np.flatnonzero(status[: out_idx.size] == Status.INCONSISTENT)
            if proposed.size == 0:
                continue
            rows = todo[cand[proposed]]
            # Untrusted multipliers (1e308, ...) may overflow; such certificates fail.
            with np.errstate(over="ignore", invalid="ignore"):
                verified = verify_batch(
                    constraint,
                    self.theta[meas[rows]],
                    lo[rows],
                    hi[rows],
                    sign[cand[proposed]],
                    decisions.sigma[proposed],
                    decisions.eps[proposed],
                    mode=self.verify,
                    P_u=P_u[cand[proposed]],
                )
            self.stats.certificates += int(verified.sum())
            rejected = int(verified.size - verified.sum())
            self.stats.certificates_rejected += rejected
            self.stats.undecided += rejected
            inconsistent[rows[verified]] = True
        return inconsistent, inside & ~inconsistent


def _split(
    strategy: SplitStrategy, front: _Frontier
) -> tuple[FloatArray, FloatArray, StateArray, int]:
    c_lo, c_hi = strategy.split(front.lo, front.hi)
    M, C, n = c_lo.shape
    state = np.repeat(front.state, C, axis=0)
    return c_lo.reshape(M * C, n), c_hi.reshape(M * C, n), state, C


def branch_and_prune(
    family: FamilyTemplate,
    parameters: FloatArray,
    box: Box,
    backend: Backend,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    settings: Settings,
    progress: ProgressCallback | None = None,
) -> SearchResult:
    """Search ``box`` for the points consistent with all but a tolerated number of measurements.

    Parameters
    ----------
    family
        Numeric template of the constraint family.
    parameters
        ``(N, p)`` measurement parameters.
    box
        Initial box; its dimension must match the family's unknowns.
    backend
        Decides positivity problems; its certificates are verified here.
    split, fallback
        Primary split strategy and the optional fallback for dead ends.
    settings
        Budget, ``min_size``, verification mode and guards.
    progress
        Optional ``callback(level, frontier_size)`` called once per level.
    """
    started = time.perf_counter()
    theta = family.check_parameters(parameters)
    if box.dim != family.dim:
        raise ConfigError(
            f"initial box has {box.dim} axes, family {family.name!r} has {family.dim} unknowns"
        )
    family.check_scale(theta, np.asarray(box.lo), np.asarray(box.hi))
    search = _Search(family, theta, backend, settings)
    try:
        result = _run(search, box, split, fallback, progress)
    finally:
        search.call.close()
    result.elapsed = time.perf_counter() - started
    result.backend_info = run_description(backend)
    return result


def _run(
    search: _Search,
    box: Box,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    progress: ProgressCallback | None,
) -> SearchResult:
    """The search proper: levels until the frontier is empty or a guard stops it."""
    N, n = search.N, search.family.dim
    settings = search.settings
    leaves: Leaves = []
    explored: list[tuple[FloatArray, FloatArray]] = []
    stop_reason = "exhausted"

    root_lo = np.asarray([box.lo], dtype=np.float64)
    root_hi = np.asarray([box.hi], dtype=np.float64)
    fresh = np.zeros((1, N), dtype=np.int8)
    frontier = _Frontier(root_lo, root_hi, fresh, np.zeros(1, dtype=np.int64))
    try:
        root = search.evaluate(root_lo, root_hi, fresh.copy())
        frontier = root.take(root.counts <= search.budget)
        while len(frontier):
            search.stats.levels += 1
            if progress is not None:
                progress(search.stats.levels, len(frontier))
            if settings.record_explored:
                explored.append((frontier.lo.copy(), frontier.hi.copy()))
            small = box_sizes(frontier.lo, frontier.hi) <= settings.min_size
            if small.any():
                done = frontier.take(small)
                leaves.append((done.lo, done.hi, done.counts, _RESOLVED))
                frontier = frontier.take(~small)
            if not len(frontier):
                break
            frontier = _next_level(search, frontier, split, fallback, leaves)
    except _StopSearch as stop:
        stop_reason = stop.reason
        if len(frontier):
            leaves.append((frontier.lo, frontier.hi, frontier.counts, _UNFINISHED))

    if stop_reason == "exhausted" and leaves:
        leaves = _tighten(search, leaves, split, fallback, settings.min_size, _cluster_tol(box))
    search.stats.solver_errors = _solver_errors(search.backend) + search.failed
    return _result(search, box, leaves, explored, stop_reason, n)


_TIGHTEN_ROUNDS = 6
#: Clusters of at most this many leaves per axis (``4^n`` leaves) are tightened.
_TIGHTEN_LEAVES = 4


def _cluster_tol(box: Box) -> float:
    return 1e-9 * float(np.max(np.subtract(box.hi, box.lo)))


def _tighten(
    search: _Search,
    leaves: Leaves,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    min_size: float,
    tol: float,
) -> Leaves:
    """Split small clusters of resolved leaves whose hull exceeds ``2 * min_size``.

    A point on a corner shared by up to ``2^n`` min-size leaves keeps them all
    (and maybe a few neighbours the test cannot refute), so their hull can
    reach several times a leaf.  Such clusters (at most ``4^n`` leaves) go
    through more levels of the search, their surviving
    children replacing them (and leaves none of whose children survive
    becoming dead ends, as in the search), until the hull is at most
    ``2 * min_size``.  Children cover their parents, so the paving stays a
    valid enclosure.  Larger clusters (a ring, a noisy region) are left alone.
    """
    lo = np.concatenate([lv[0] for lv in leaves])
    hi = np.concatenate([lv[1] for lv in leaves])
    counts = np.concatenate([lv[2] for lv in leaves]).astype(np.int64)
    kinds = np.concatenate([np.full(lv[0].shape[0], lv[3], dtype=np.int8) for lv in leaves])
    n = lo.shape[1]
    try:
        for _ in range(_TIGHTEN_ROUNDS):
            resolved = np.flatnonzero(kinds == _RESOLVED)
            if resolved.size == 0:
                break
            labels = connected_components(lo[resolved], hi[resolved], tol)
            targets = []
            for lab in range(int(labels.max()) + 1):
                members = resolved[labels == lab]
                hull = np.prod(hi[members].max(axis=0) - lo[members].min(axis=0))
                if members.size <= _TIGHTEN_LEAVES**n and hull > 2 * min_size:
                    targets.append(members)
            if not targets:
                break
            parents = np.concatenate(targets)
            per_parent = 1 + sum(
                s.split(lo[:1], hi[:1])[0].shape[1] for s in (split, fallback) if s
            )
            if search.stats.boxes_evaluated + parents.size * per_parent > search.settings.max_boxes:
                break  # the guard also bounds this optional pass
            search.stats.tightened += parents.size
            state = np.zeros((parents.size, search.N), dtype=np.int8)
            frontier = search.evaluate(lo[parents], hi[parents], state)
            ends: Leaves = []
            children = _next_level(search, frontier, split, fallback, ends)
            keep = np.ones(lo.shape[0], dtype=bool)
            keep[parents] = False
            new_lo = [lo[keep], children.lo, *(e[0] for e in ends)]
            new_hi = [hi[keep], children.hi, *(e[1] for e in ends)]
            new_counts = [counts[keep], children.counts, *(e[2] for e in ends)]
            new_kinds = [
                kinds[keep],
                np.full(len(children), _RESOLVED, dtype=np.int8),
                *(np.full(e[0].shape[0], _DEAD_END, dtype=np.int8) for e in ends),
            ]
            lo, hi = np.concatenate(new_lo), np.concatenate(new_hi)
            counts, kinds = np.concatenate(new_counts), np.concatenate(new_kinds)
    except _StopSearch:
        pass  # the leaves before this round are a complete answer already
    return [(lo[kinds == k], hi[kinds == k], counts[kinds == k], int(k)) for k in np.unique(kinds)]


def _next_level(
    search: _Search,
    frontier: _Frontier,
    split: SplitStrategy,
    fallback: SplitStrategy | None,
    leaves: Leaves,
) -> _Frontier:
    """Split every frontier box; return the surviving children, record dead ends."""
    c_lo, c_hi, c_state, C = _split(split, frontier)
    if search.stats.boxes_evaluated + c_lo.shape[0] > search.settings.max_boxes:
        raise _StopSearch("max_boxes")
    children = search.evaluate(c_lo, c_hi, c_state)
    alive = children.counts <= search.budget
    M = len(frontier)
    dead = np.asarray(~alive.reshape(M, C).any(axis=1), dtype=bool)
    survivors = [children.take(alive)]
    if fallback is not None and dead.any():
        rescued = _fallback(search, frontier, children, C, dead, fallback)
        survivors.append(rescued[0])
        dead[np.flatnonzero(dead)[rescued[1]]] = False
    if dead.any():
        ends = frontier.take(dead)
        leaves.append((ends.lo, ends.hi, ends.counts, _DEAD_END))
    return _Frontier(
        np.concatenate([s.lo for s in survivors]),
        np.concatenate([s.hi for s in survivors]),
        np.concatenate([s.state for s in survivors]),
        np.concatenate([s.counts for s in survivors]),
    )


def _fallback(
    search: _Search,
    frontier: _Frontier,
    children: _Frontier,
    C: int,
    dead: BoolArray,
    fallback: SplitStrategy,
) -> tuple[_Frontier, BoolArray]:
    """Divide dead-end parents again; return surviving children and which parents they rescue."""
    parents = frontier.take(dead)
    Md, N = len(parents), search.N
    n = parents.lo.shape[1]
    f_lo, f_hi = fallback.split(parents.lo, parents.hi)
    C2 = f_lo.shape[1]
    if search.stats.boxes_evaluated + Md * C2 > search.settings.max_boxes:
        raise _StopSearch("max_boxes")
    search.stats.fallback_splits += Md
    state = np.repeat(parents.state[:, None, :], C2, axis=1)
    idx = np.flatnonzero(dead)
    p_lo = children.lo.reshape(-1, C, n)[idx]
    p_hi = children.hi.reshape(-1, C, n)[idx]
    p_state = children.state.reshape(-1, C, N)[idx]
    for c in range(C):
        # A fallback child inside primary child c inherits all c has settled.
        within = np.all((p_lo[:, None, c] <= f_lo) & (f_hi <= p_hi[:, None, c]), axis=2)
        state = np.where(within[:, :, None], p_state[:, None, c, :], state)
    result = search.evaluate(
        f_lo.reshape(Md * C2, n), f_hi.reshape(Md * C2, n), state.reshape(Md * C2, N)
    )
    alive = result.counts <= search.budget
    rescued = np.asarray(alive.reshape(Md, C2).any(axis=1), dtype=bool)
    return result.take(alive), rescued


def _cluster_labels(
    lo: FloatArray, hi: FloatArray, kinds: NDArray[np.int8], tol: float
) -> NDArray[np.int64]:
    """Connected components, computed apart for dead ends and for the other leaves.

    A dead end holds no point with at most ``b`` violated measurements (all
    its children were pruned), so it must not widen the hull of a cluster of
    leaves that may hold such points.
    """
    labels = np.zeros(lo.shape[0], dtype=np.int64)
    offset = 0
    for group in (kinds != _DEAD_END, kinds == _DEAD_END):
        members = np.flatnonzero(group)
        if members.size:
            labels[members] = connected_components(lo[members], hi[members], tol) + offset
            offset = int(labels[members].max()) + 1
    return labels


def _result(
    search: _Search,
    box: Box,
    leaves: Leaves,
    explored: list[tuple[FloatArray, FloatArray]],
    stop_reason: str,
    n: int,
) -> SearchResult:
    if leaves:
        lo = np.concatenate([lv[0] for lv in leaves])
        hi = np.concatenate([lv[1] for lv in leaves])
        counts = np.concatenate([lv[2] for lv in leaves]).astype(np.int64)
        kinds = np.concatenate([np.full(lv[0].shape[0], lv[3], dtype=np.int8) for lv in leaves])
        order = np.lexsort(tuple(lo[:, k] for k in reversed(range(n))))
        lo, hi, counts, kinds = lo[order], hi[order], counts[order], kinds[order]
    else:
        lo = hi = np.zeros((0, n))
        counts = np.zeros(0, dtype=np.int64)
        kinds = np.zeros(0, dtype=np.int8)
    labels = _cluster_labels(lo, hi, kinds, _cluster_tol(box))
    sizes = box_sizes(lo, hi)
    ranked = []
    for lab in range(int(labels.max()) + 1 if len(labels) else 0):
        members = np.flatnonzero(labels == lab)
        cluster = Cluster(
            lo=tuple(float(v) for v in lo[members].min(axis=0)),
            hi=tuple(float(v) for v in hi[members].max(axis=0)),
            support=int(members.size),
            outliers=int(counts[members].min()),
            leaves=tuple(int(i) for i in members),
        )
        resolved = bool(np.any(kinds[members] == _RESOLVED))
        # Outlier counts are compared between boxes of one resolution only: a
        # large dead end always has fewer certified outliers than a small box.
        resolution = 0.0 if resolved else float(sizes[members].min())
        ranked.append(
            (
                (
                    not resolved,
                    resolution,
                    cluster.outliers,
                    -cluster.support,
                    cluster.size,
                    cluster.lo,
                ),
                cluster,
            )
        )
    ranked.sort(key=lambda item: item[0])
    clusters = [cluster for _, cluster in ranked]
    return SearchResult(
        family=search.family.name,
        initial_box=box,
        n_measurements=search.N,
        outliers_tolerated=search.budget,
        leaves_lo=lo,
        leaves_hi=hi,
        leaf_outliers=counts,
        leaf_kinds=kinds,
        clusters=clusters,
        stop_reason=stop_reason,
        stats=search.stats,
        settings=search.settings.to_dict(),
        elapsed=0.0,
        explored=explored,
    )
