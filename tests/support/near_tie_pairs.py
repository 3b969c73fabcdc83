"""Near-tie (box, range) pairs, the engine's per-pair pipeline and an exact audit.

Shared by ``tests/backends/test_near_ties.py`` (small counts) and
``benchmarks/bench_soundness.py`` (the full sweep, which puts ``tests/support/`` on
``sys.path`` to import this module).

Pairs (:func:`near_tie_pairs`, vectorised, fixed seed)
    Boxes with widths log-uniform in [1e-9, 1e2] (per axis, any aspect ratio),
    centres at log-uniform distances 1e-2..1e6 from the origin in random
    directions; robots near the box (inside it, on a face's slab, or up to
    10^4 box diagonals away) or far from it (up to 1e6).  The range is placed
    at a relative distance ``delta`` (log-uniform in +-[1e-12, 1e-3], half of
    each sign) from a tie: ``R^2 = d^2 (1 + delta)`` with ``d = d_min`` or
    ``d_max`` (the float distances from the robot to the box) and ``R`` the
    range ``r`` (``range2d``, ``range3d``) or, for the bounded families, the
    outer radius ``r + e`` or the inner radius ``r - e``.  The parameters of
    the bounded families are built as ``sosbox_range.models.families.family_parameters``
    builds them, with a per-pair ``e``: ``r_lo = max(r - e, 0)`` in floating
    point.  Optionally the whole instance is multiplied by ``2**scale_exp``
    (exact unless it under- or overflows).

Exact geometry (:func:`exact_inconsistent`)
    The float data are dyadic rationals.  Each pair's numbers are multiplied by
    a power of two that makes all of them integers (exactly, ``np.ldexp``), and
    ``d_min^2``, ``d_max^2``, ``r^2``, ``(r + e)^2`` and ``max(r - e, 0)^2`` are
    computed with Python integers (numpy object arrays): exact rational
    arithmetic, about a microsecond per pair.  A measurement is inconsistent
    with the box iff ``r^2 < d_min^2`` or ``r^2 > d_max^2`` (equality model), or
    ``(r + e)^2 < d_min^2`` or ``max(r - e, 0)^2 > d_max^2`` (bounded error, with
    the exact ``r - e``, not the rounded ``r_lo`` parameter).
    :func:`exact_inconsistent_fraction` is the same test written plainly with
    :class:`fractions.Fraction` (slow), to cross-check the fast one.

Pipeline (:func:`run_pipeline`)
    The engine's own ``SearchContext.test_pairs`` (normalisation, sample-sign check,
    ``backend.decide``, ``verify_batch``) on chunks of pairs.  A *false prune*
    is a pair it certifies inconsistent while the exact geometry says the
    measurement is consistent with the box.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.core.settings import Settings
from sosbox.engine.context import SearchContext
from sosbox.plugins.manager import get_registry
from sosbox_range.models.families import build_family

#: The families whose geometry this module knows: a position unknown and a range
#: (or a band around it).  Families with further unknowns need a generator of their own.
FAMILY_NAMES = ("range2d", "range3d", "range2d-bounded", "range3d-bounded")

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

__all__ = [
    "FAMILY_NAMES",
    "UNIT_ROUNDOFF",
    "Audit",
    "ExactGeometry",
    "NearTiePairs",
    "PipelineResult",
    "audit",
    "exact_inconsistent",
    "exact_inconsistent_fraction",
    "near_tie_pairs",
    "run_pipeline",
]

UNIT_ROUNDOFF = 2.0**-53
DELTA_RANGE = (1e-12, 1e-3)
WIDTH_RANGE = (1e-9, 1e2)
OFFSET_RANGE = (1e-2, 1e6)
#: Pairs per call of ``test_pairs`` (the engine's own batch limit).
CHUNK = 65_536


@dataclass(frozen=True)
class NearTiePairs:
    """``K`` (box, measurement) pairs of one family, near a tie by construction.

    ``target`` is 0 where the tied distance is ``d_min``, 1 where it is
    ``d_max``; ``radius`` is 0 for ``r`` (equality model), 1 for the outer
    radius ``r + e``, 2 for the inner radius ``r - e``; ``delta`` is the
    intended relative offset ``R^2 / d^2 - 1`` (before rounding).
    """

    family: str
    lo: FloatArray
    hi: FloatArray
    theta: FloatArray
    target: NDArray[np.int8]
    radius: NDArray[np.int8]
    delta: FloatArray
    scale_exp: int = 0

    @property
    def dim(self) -> int:
        return int(self.lo.shape[1])

    @property
    def bounded(self) -> bool:
        return self.family.endswith("-bounded")

    def __len__(self) -> int:
        return int(self.lo.shape[0])

    def take(self, rows: IntArray | BoolArray) -> NearTiePairs:
        return NearTiePairs(
            self.family,
            self.lo[rows],
            self.hi[rows],
            self.theta[rows],
            self.target[rows],
            self.radius[rows],
            self.delta[rows],
            self.scale_exp,
        )


def _float_distances(
    p: FloatArray, lo: FloatArray, hi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    gap = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    far = np.maximum(np.abs(p - lo), np.abs(p - hi))
    return np.sqrt(np.sum(gap * gap, axis=1)), np.sqrt(np.sum(far * far, axis=1))


def _log_uniform(rng: np.random.Generator, low: float, high: float, size: Any) -> FloatArray:
    return np.asarray(np.exp(rng.uniform(np.log(low), np.log(high), size)), dtype=np.float64)


def _unit_vectors(rng: np.random.Generator, K: int, n: int) -> FloatArray:
    v = rng.normal(size=(K, n))
    return np.asarray(v / np.linalg.norm(v, axis=1, keepdims=True), dtype=np.float64)


def near_tie_pairs(family: str, count: int, seed: int, scale_exp: int = 0) -> NearTiePairs:
    """``count`` pairs of ``family`` within 1e-12..1e-3 relative of a tie (fixed ``seed``)."""
    if family not in FAMILY_NAMES:
        raise KeyError(family)
    n = int(family[5])
    bounded = family.endswith("-bounded")
    rng = np.random.default_rng([seed, n, int(bounded)])
    parts: list[NearTiePairs] = []
    have = 0
    while have < count:
        K = max(count - have, 16) + 16
        # Boxes: a base width per box, each axis up to 10^3 narrower (any aspect ratio).
        base = _log_uniform(rng, *WIDTH_RANGE, K)
        aspect = 10.0 ** (-rng.uniform(0.0, 1.0, (K, n)) * rng.choice([0.0, 3.0], (K, 1)))
        width = np.clip(base[:, None] * aspect, *WIDTH_RANGE)
        centre = _unit_vectors(rng, K, n) * _log_uniform(rng, *OFFSET_RANGE, K)[:, None]
        lo, hi = centre - 0.5 * width, centre + 0.5 * width
        diag = np.linalg.norm(hi - lo, axis=1)
        # Robots: near the box (0.1 to 10^4 diagonals from its centre; some inside,
        # some on the slab of a face), or far (up to 1e6 away).
        near = _log_uniform(rng, 0.1, 1e4, K) * diag
        far = _log_uniform(rng, 1.0, 1e6, K)
        distance = np.where(rng.uniform(size=K) < 0.8, near, np.maximum(far, diag))
        p = centre + _unit_vectors(rng, K, n) * distance[:, None]
        on_slab = rng.uniform(size=K) < 0.15
        axis = rng.integers(0, n, K)
        inside = rng.uniform(lo[np.arange(K), axis], hi[np.arange(K), axis])
        p[on_slab, axis[on_slab]] = inside[on_slab]
        d_min, d_max = _float_distances(p, lo, hi)
        target = rng.integers(0, 2, K).astype(np.int8)
        target[d_min <= 0.0] = 1  # robot inside the box: only d_max can be tied
        delta = rng.choice([-1.0, 1.0], K) * _log_uniform(rng, *DELTA_RANGE, K)
        tied = np.where(target == 0, d_min, d_max)
        R = np.sqrt(tied * tied * (1.0 + delta))
        if bounded:
            radius = rng.integers(1, 3, K).astype(np.int8)  # 1: r + e, 2: r - e
            e = R * _log_uniform(rng, 1e-8, 1.0, K)
            r = np.where(radius == 1, R - e, R + e)
            # As sosbox_range.models.families.family_parameters builds them (per-pair e).
            theta = np.column_stack([p, r, e, np.maximum(r - e, 0.0)])
            ok = (r >= 0.0) & (e > 0.0)
        else:
            radius = np.zeros(K, dtype=np.int8)
            theta = np.column_stack([p, R])
            ok = np.ones(K, dtype=bool)
        ok &= np.all(lo < hi, axis=1) & np.all(np.isfinite(theta), axis=1) & (tied > 0.0)
        if scale_exp:
            lo, hi, theta = (np.ldexp(a, scale_exp) for a in (lo, hi, theta))
            ok &= np.all(lo < hi, axis=1) & np.all(np.isfinite(theta), axis=1)
        rows = np.flatnonzero(ok)[: count - have]
        parts.append(
            NearTiePairs(family, lo, hi, theta, target, radius, delta, scale_exp).take(rows)
        )
        have += rows.size
    return NearTiePairs(
        family,
        np.concatenate([q.lo for q in parts]),
        np.concatenate([q.hi for q in parts]),
        np.concatenate([q.theta for q in parts]),
        np.concatenate([q.target for q in parts]),
        np.concatenate([q.radius for q in parts]),
        np.concatenate([q.delta for q in parts]),
        scale_exp,
    )


# ----------------------------------------------------------------------------- exact geometry


@dataclass(frozen=True)
class ExactGeometry:
    """Exact answers per pair.

    ``inconsistent``: the measurement is inconsistent with the box.
    ``relative``: how far the measurement is from the nearest tie that decides,
    relative to the data: ``d_min^2 - R_out^2`` or ``R_in^2 - d_max^2`` (the
    larger; positive exactly for inconsistent pairs, ``R_out = R_in = r`` for
    the equality model) divided by ``|data|^2``, ``|data|`` the largest absolute
    value among the pair's numbers (coordinates, ``r``, ``e``).  Computed
    exactly and rounded once, so it does not depend on the instance's scale.
    """

    inconsistent: BoolArray
    relative: FloatArray

    def prefix(self, count: int) -> ExactGeometry:
        return ExactGeometry(self.inconsistent[:count], self.relative[:count])


_to_int = np.frompyfunc(int, 1, 1)


def _exact_inputs(pairs: NearTiePairs) -> FloatArray:
    n = pairs.dim
    radii = pairs.theta[:, n : n + 2] if pairs.bounded else pairs.theta[:, n : n + 1]
    return np.asarray(
        np.column_stack([pairs.lo, pairs.hi, pairs.theta[:, :n], radii]), dtype=np.float64
    )


def exact_inconsistent(pairs: NearTiePairs, chunk: int = 100_000) -> ExactGeometry:
    """Exact geometric answers for every pair (vectorised integer arithmetic, in chunks)."""
    parts = [
        _exact_chunk(pairs.take(np.arange(start, min(start + chunk, len(pairs)))))
        for start in range(0, len(pairs), chunk)
    ]
    return ExactGeometry(
        np.concatenate([g.inconsistent for g in parts]),
        np.concatenate([g.relative for g in parts]),
    )


def _exact_chunk(pairs: NearTiePairs) -> ExactGeometry:
    n = pairs.dim
    V = _exact_inputs(pairs)
    if not np.all(np.isfinite(V)):
        raise ValueError("non-finite pair data")
    _, exponent = np.frexp(V)
    # x = m 2^E with a 53-bit m in [1/2, 1): x 2^(53 - E) is an integer, for every x
    # of the row when the row's largest 53 - E is used.
    shift = np.max(np.where(V != 0.0, 53 - exponent.astype(np.int64), -(2**31)), axis=1)
    shift = np.maximum(shift, -1000)
    with np.errstate(over="ignore"):
        scaled = np.ldexp(V, shift[:, None].astype(np.int32))
    exact = np.all(np.isfinite(scaled), axis=1) & np.all(scaled == np.round(scaled), axis=1)
    result = np.zeros(len(pairs), dtype=bool)
    relative = np.full(len(pairs), np.nan)
    rows = np.flatnonzero(exact)
    if rows.size:
        Z = _to_int(scaled[rows])
        inc, diff = _integer_geometry(Z, n, pairs.bounded)
        size = np.abs(Z).max(axis=1)
        result[rows] = inc
        relative[rows] = (diff / (size * size)).astype(np.float64)  # int / int: rounded once
    rest = np.flatnonzero(~exact)  # a spread too wide for one float scaling (not generated)
    result[rest] = exact_inconsistent_fraction(pairs, rest)
    return ExactGeometry(result, relative)


def _integer_geometry(Z: NDArray[Any], n: int, bounded: bool) -> tuple[BoolArray, NDArray[Any]]:
    L, H, P = Z[:, :n], Z[:, n : 2 * n], Z[:, 2 * n : 3 * n]
    zero = np.zeros_like(L)
    gap = np.maximum(np.maximum(L - P, P - H), zero)
    far = np.maximum(np.abs(P - L), np.abs(P - H))
    dmin2 = (gap * gap).sum(axis=1)
    dmax2 = (far * far).sum(axis=1)
    r = Z[:, 3 * n]
    if bounded:
        e = Z[:, 3 * n + 1]
        outer = r + e
        inner = np.maximum(r - e, zero[:, 0])
    else:
        outer = inner = r
    below = dmin2 - outer * outer  # > 0: the outer circle misses the box
    above = inner * inner - dmax2  # > 0: the inner circle encloses the box
    inc = np.asarray((below > 0) | (above > 0), dtype=bool)
    return inc, np.maximum(below, above)


def exact_inconsistent_fraction(pairs: NearTiePairs, rows: IntArray) -> BoolArray:
    """The exact answer for ``pairs[rows]``, plainly with :class:`fractions.Fraction`."""
    n = pairs.dim
    out = np.zeros(rows.size, dtype=bool)
    for i, k in enumerate(rows):
        lo = [Fraction(float(v)) for v in pairs.lo[k]]
        hi = [Fraction(float(v)) for v in pairs.hi[k]]
        th = [Fraction(float(v)) for v in pairs.theta[k]]
        p, r = th[:n], th[n]
        dmin2 = Fraction(0)
        dmax2 = Fraction(0)
        for a, b, q in zip(lo, hi, p, strict=True):
            gap = max(a - q, q - b, Fraction(0))
            far = max(abs(q - a), abs(q - b))
            dmin2 += gap * gap
            dmax2 += far * far
        if pairs.bounded:
            e = th[n + 1]
            outer, inner = r + e, max(r - e, Fraction(0))
        else:
            outer = inner = r
        out[i] = outer * outer < dmin2 or inner * inner > dmax2
    return out


# ----------------------------------------------------------------------------- pipeline


@dataclass
class PipelineResult:
    """The engine's verdicts on every pair and its work counters."""

    certified: BoolArray
    seconds: float
    stats: dict[str, int] = field(default_factory=dict)


def make_backend(family: str, backend: str, options: dict[str, Any] | None = None) -> Any:
    """A registered backend for ``family``, built as the engine builds it."""
    template = build_family(family)
    return get_registry().backends.get(backend).factory(template, dict(options or {}))


def run_pipeline(
    pairs: NearTiePairs,
    backend: str,
    options: dict[str, Any] | None = None,
    verify: str = "margin",
    chunk: int = CHUNK,
) -> PipelineResult:
    """Run ``SearchContext.test_pairs`` (what the engine does per pair) on every pair."""
    template = build_family(pairs.family)
    solver = make_backend(pairs.family, backend, options)
    settings = Settings(backend=backend, verify=verify)
    certified = np.zeros(len(pairs), dtype=bool)
    totals: dict[str, int] = {}
    started = time.perf_counter()
    for start in range(0, len(pairs), chunk):
        stop = min(start + chunk, len(pairs))
        theta = template.check_parameters(pairs.theta[start:stop])
        search = SearchContext(template, theta, solver, settings)
        out, _ = search.test_pairs(
            pairs.lo[start:stop], pairs.hi[start:stop], np.arange(stop - start, dtype=np.int64)
        )
        certified[start:stop] = out
        for key in ("solves", "certificates", "certificates_rejected", "undecided"):
            totals[key] = totals.get(key, 0) + int(getattr(search.stats, key))
    return PipelineResult(certified, time.perf_counter() - started, totals)


# ----------------------------------------------------------------------------- audit


@dataclass(frozen=True)
class Audit:
    """One (family, backend) row of the sweep."""

    family: str
    backend: str
    pairs: int
    certified: int
    geometric: int
    undecided: int
    false_prunes: IntArray
    seconds: float
    stats: dict[str, int]

    @property
    def ok(self) -> bool:
        return self.false_prunes.size == 0


def audit(
    pairs: NearTiePairs, geometry: ExactGeometry, result: PipelineResult, backend: str
) -> Audit:
    """Compare the pipeline's certificates with the exact geometry.

    Every false prune found by the fast exact check is confirmed with
    :class:`fractions.Fraction` (a disagreement between the two raises).
    """
    certified = result.certified
    false = np.flatnonzero(certified & ~geometry.inconsistent)
    if false.size:
        confirm = exact_inconsistent_fraction(pairs, false)
        if np.any(confirm):
            raise AssertionError("the integer and the Fraction geometry disagree")
    return Audit(
        family=pairs.family,
        backend=backend,
        pairs=len(pairs),
        certified=int(certified.sum()),
        geometric=int(geometry.inconsistent.sum()),
        undecided=int(np.sum(geometry.inconsistent & ~certified)),
        false_prunes=false,
        seconds=result.seconds,
        stats=result.stats,
    )
