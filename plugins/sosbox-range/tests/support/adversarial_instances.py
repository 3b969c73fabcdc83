"""End-to-end range-mapping instances with a known beacon and adversarial outliers.

The generator and checker of the containment sweep: the fast test tier
``tests/test_containment_sweep.py`` and ``benchmarks/bench_containment.py``
(which puts this directory on ``sys.path``) both use it.

An instance is named by a :class:`Case` (instance kind, outlier kind,
dimension, model, seed); :func:`make_instance` builds it deterministically and
:func:`run_instance` maps it and checks that the true beacon (and, for
collinear / coplanar robots, its mirror image) lies in the returned paving.

Instance kinds: ``random`` robots around the beacon; ``collinear`` (2D: all
on one line; 3D: all in one plane; the mirror image of the beacon across it is
consistent with every inlier and must be contained too); ``on_trajectory``
(1..3 robot positions exactly at the beacon, range 0); ``duplicated`` (3..7
distinct positions, each repeated with the same range); ``zero_ranges`` (30..50 %
of the ranges are 0: robots at the beacon, or within ``E`` of it in the bounded
model); ``far`` (everything offset by 1e3..1e6 per axis); ``tiny`` and
``large`` (lengths scaled by 2^-20 (float geometry: 1e-6) and 1e4).

Exact data, so that the check needs no tolerance
------------------------------------------------
The guarantee is "every point consistent with all but ``b`` measurements lies
in the union of the leaves".  A beacon whose ranges were rounded to floats is
not exactly consistent with them (and an over-determined set of rounded
ranges has no exactly consistent point at all), so the instances are built
from exact data instead:

* *lattice* geometry: a robot sits at ``beacon + s * M v`` where ``v`` is an
  integer vector of integer length ``c`` (Pythagorean triples in 2D,
  quadruples in 3D), ``M`` an integer rotation-and-scaling matrix (from a
  Pythagorean pair in 2D or an integer quaternion in 3D, scaling lengths by
  an integer ``k``) and ``s`` a power of two, or 1e4; the beacon sits on the
  grid ``s Z^n``, far instances are shifted by an integer vector of size
  1e3..1e6.  Every coordinate and every range ``s k c`` is then a float
  exactly, and so is the bounded-error noise (a multiple of ``E / 8``, ``E``
  a dyadic multiple of the lattice unit ``s k``), including noise of exactly
  ``+E`` or ``-E``: the truth lies exactly on the band's edge.
* *float* geometry (bounded-error model only, random directions): noise is
  drawn in ``+-0.999 E``, so the truth is consistent with a margin of
  ``0.001 E``, far above the rounding of the computed distances.

The truth is therefore exactly consistent with every inlier, and containment
is checked with ``tol = 0`` (leaves are closed boxes: a truth lying exactly
on a leaf face, common on the dyadic grid, is contained).

Outliers (at most ``b = floor(f N)`` rows, chosen at random, ranges replaced):
``decoy`` (all agree on one fake beacon near the true one: ranges to it, with
noise within the band in the bounded model), ``random``, ``zero``, ``huge``
(1e3..1e6 times the largest range) and ``band_edge`` (true distance
``+- (E + delta)``, ``delta`` one ulp, 1e-9 or 1e-3 of the lattice unit).

Besides containment, :func:`run_instance` checks that no leaf containing the
truth has more certified-inconsistent measurements than there are outliers
(a certificate against an inlier on a box holding the truth is a false
prune, even when the budget hides it).
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

import sosbox
from sosbox.engine.result import SearchResult
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.mapping.search import map_beacon
from sosbox_range.models.bounds import default_box
from sosbox_range.models.families import build_family, family_name, family_parameters

__all__ = [
    "DIMS",
    "KINDS",
    "MODELS",
    "OUTLIER_KINDS",
    "Case",
    "Instance",
    "Outcome",
    "check_result",
    "make_instance",
    "parse_case",
    "run_instance",
    "search_instance",
    "sweep_cases",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

KINDS = (
    "random",
    "collinear",
    "on_trajectory",
    "duplicated",
    "zero_ranges",
    "far",
    "tiny",
    "large",
)
OUTLIER_KINDS = ("none", "decoy", "random", "zero", "huge", "band_edge")
DIMS = (2, 3)
MODELS = ("exact", "bounded")

#: 2^-20 (about 0.95e-6): the "tiny units" scale of lattice instances, a power
#: of two so that the data stay exact; float instances use 1e-6 itself.
TINY = 2.0**-20
LARGE = 1e4

#: Largest integer length of a lattice vector, per dimension.
_REACH = {2: 25, 3: 13}
#: Pythagorean pairs (a, b), a^2 + b^2 = k^2, for 2D integer rotations.
_PAIRS_2D = ((1, 0), (0, 1), (3, 4), (4, 3), (5, 12), (12, 5), (8, 15))
#: Heights h (beacon above the robots' line or plane) with many integer distances.
_HEIGHTS = {2: (12, 15, 20, 24), 3: (2, 3, 6)}


@dataclass(frozen=True)
class Case:
    """The name of one instance: everything else follows from it."""

    kind: str
    outlier_kind: str
    dim: int
    model: str
    seed: int

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown instance kind {self.kind!r}")
        if self.outlier_kind not in OUTLIER_KINDS:
            raise ValueError(f"unknown outlier kind {self.outlier_kind!r}")
        if self.dim not in DIMS:
            raise ValueError(f"dim must be 2 or 3, got {self.dim!r}")
        if self.model not in MODELS:
            raise ValueError(f"unknown model {self.model!r}")

    @property
    def label(self) -> str:
        """``kind/outlier_kind/dim/model/seed`` (what :func:`parse_case` reads)."""
        return f"{self.kind}/{self.outlier_kind}/{self.dim}/{self.model}/{self.seed}"


def parse_case(text: str) -> Case:
    """The :class:`Case` of a :attr:`Case.label`."""
    parts = text.split("/")
    if len(parts) != 5:
        raise ValueError(f"expected kind/outliers/dim/model/seed, got {text!r}")
    kind, outliers, dim, model, seed = parts
    return Case(kind, outliers, int(dim), model, int(seed))


def sweep_cases(
    seeds: Iterable[int],
    kinds: Sequence[str] = KINDS,
    outlier_kinds: Sequence[str] = OUTLIER_KINDS,
    dims: Sequence[int] = DIMS,
    models: Sequence[str] = MODELS,
) -> list[Case]:
    """Every combination, once per seed (seed-major order)."""
    return [
        Case(kind, outliers, dim, model, seed)
        for seed in seeds
        for kind in kinds
        for outliers in outlier_kinds
        for dim in dims
        for model in models
    ]


@dataclass(frozen=True)
class Instance:
    """One mapping problem with its truth and the settings to map it with.

    ``unit`` is the lattice unit ``s k`` (float geometry: ``s``): sizes are
    reported in ``unit^dim``.  ``outlier_rows`` are the replaced measurements.
    ``path`` is ``"map"`` (:func:`~sosbox_range.mapping.search.map_beacon`, which
    re-centres far data) or ``"search"`` (:func:`sosbox.search` directly, on
    ``box`` or, when None, on :func:`~sosbox_range.models.bounds.default_box`).
    """

    case: Case
    lattice: bool
    positions: FloatArray
    ranges: FloatArray
    truth: FloatArray
    mirror: FloatArray | None
    unit: float
    error_bound: float
    outlier_rows: tuple[int, ...]
    settings: dict[str, Any]
    path: str
    box: tuple[tuple[float, ...], tuple[float, ...]] | None

    @property
    def n(self) -> int:
        """Number of measurements."""
        return int(self.ranges.shape[0])

    @property
    def budget(self) -> int:
        """Outliers tolerated: ``floor(outlier_fraction * N)``."""
        return sosbox.Settings(**self.settings).budget(self.n)

    def describe(self) -> str:
        """A reproducer: the case, the settings and the data as exact hex floats."""

        def hexes(a: FloatArray) -> str:
            return repr([float(v).hex() for v in np.ravel(a)])

        lines = [
            f"case {self.case.label} (make_instance(parse_case({self.case.label!r})))",
            f"  geometry={'lattice' if self.lattice else 'float'} N={self.n} "
            f"budget={self.budget} outliers={len(self.outlier_rows)} "
            f"rows={list(self.outlier_rows)}",
            f"  path={self.path} error_bound={self.error_bound!r} unit={self.unit!r} "
            f"box={self.box!r}",
            f"  settings={self.settings!r}",
            f"  truth={self.truth.tolist()!r} mirror="
            f"{None if self.mirror is None else self.mirror.tolist()!r}",
            f"  positions(hex)={hexes(self.positions)}",
            f"  ranges(hex)={hexes(self.ranges)}",
        ]
        return "\n".join(lines)


@cache
def _lattice(dim: int) -> tuple[IntArray, IntArray]:
    """Nonzero integer vectors of integer length <= the reach, and their lengths."""
    reach = _REACH[dim]
    g = np.arange(-reach, reach + 1)
    v = np.stack([a.ravel() for a in np.meshgrid(*([g] * dim), indexing="ij")], axis=1)
    n2 = np.sum(v * v, axis=1)
    c = np.rint(np.sqrt(n2)).astype(np.int64)
    keep = (c * c == n2) & (n2 > 0) & (c <= reach)
    return v[keep].astype(np.int64), c[keep]


@cache
def _flat_lattice(dim: int, h: int) -> tuple[IntArray, IntArray]:
    """Vectors from a beacon at height h to robots on the line / plane below it.

    2D: ``(u, -h)`` with ``u^2 + h^2`` a square and ``|u| <= 3h``; 3D:
    ``(u, v, -h)`` likewise with ``|u|, |v| <= 3h``.
    """
    g = np.arange(-3 * h, 3 * h + 1)
    grids = np.meshgrid(*([g] * (dim - 1)), indexing="ij")
    flat = np.stack([a.ravel() for a in grids], axis=1)
    v = np.column_stack([flat, np.full(flat.shape[0], -h)])
    n2 = np.sum(v * v, axis=1)
    c = np.rint(np.sqrt(n2)).astype(np.int64)
    keep = c * c == n2
    return v[keep].astype(np.int64), c[keep]


def _rotation(rng: np.random.Generator, dim: int) -> tuple[IntArray, int]:
    """An integer matrix ``M = k R`` (R orthogonal) and its integer scale ``k``."""
    if dim == 2:
        a, b = _PAIRS_2D[int(rng.integers(len(_PAIRS_2D)))]
        a, b = a * int(rng.choice([-1, 1])), b * int(rng.choice([-1, 1]))
        M = np.array([[a, -b], [b, a]], dtype=np.int64)
        if rng.random() < 0.5:
            M[:, 1] *= -1  # a reflection
        return M, math.isqrt(a * a + b * b)
    while True:
        w, x, y, z = (int(t) for t in rng.integers(-1, 3, size=4))
        k = w * w + x * x + y * y + z * z
        if 0 < k <= 9:
            break
    M = np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ],
        dtype=np.int64,
    )
    return M, k


def _scale(rng: np.random.Generator, kind: str, lattice: bool) -> float:
    if kind == "tiny":
        return TINY if lattice else 1e-6
    if kind == "large":
        return LARGE
    if kind == "far":
        return float(rng.choice([1.0, 0.5]))
    return float(rng.choice([0.25, 0.5, 1.0, 2.0]))


def _count(rng: np.random.Generator, low: int = 8, high: int = 60) -> int:
    """A log-uniform number of measurements in [low, high]."""
    return int(np.clip(round(math.exp(rng.uniform(math.log(low), math.log(high)))), low, high))


def _fraction(rng: np.random.Generator, outlier_kind: str, n: int) -> float:
    choices = [0.0, 0.1, 0.2, 0.3] if outlier_kind == "none" else [0.1, 0.2, 0.3]
    choices = [f for f in choices if outlier_kind == "none" or math.floor(f * n + 1e-9) >= 1]
    return float(rng.choice(choices))


@dataclass
class _Geometry:
    vectors: IntArray  # (N, dim) robot - beacon, before rotation (lattice units)
    lengths: IntArray  # (N,)
    mirror_vector: IntArray | None = None  # mirror - beacon, before rotation
    zero_rows: list[int] = field(default_factory=list)  # rows that report range 0


def _pick(rng: np.random.Generator, pool: int, n: int) -> IntArray:
    """``n`` indices into ``range(pool)``: distinct while possible, then repeated."""
    first = rng.permutation(pool)[: min(n, pool)]
    rest = rng.integers(0, pool, size=n - first.size)
    return np.asarray(rng.permutation(np.concatenate([first, rest])), dtype=np.int64)


def _lattice_geometry(
    rng: np.random.Generator, kind: str, dim: int, n: int, bounded: bool, e_units: float
) -> _Geometry:
    if kind == "collinear":
        h = int(rng.choice(_HEIGHTS[dim]))
        v, c = _flat_lattice(dim, h)
        rows = _pick(rng, v.shape[0], n)
        mirror = np.zeros(dim, dtype=np.int64)
        mirror[-1] = -2 * h
        return _Geometry(v[rows], c[rows], mirror)
    v, c = _lattice(dim)
    if kind == "duplicated":
        distinct = int(rng.integers(dim + 1, dim + 5))
        base = rng.choice(v.shape[0], size=distinct, replace=False)
        rows = np.concatenate([base, rng.choice(base, size=max(n - distinct, 0))])
        rows = rng.permutation(rows)
        return _Geometry(v[rows], c[rows])
    rows = rng.choice(v.shape[0], size=n, replace=n > v.shape[0])
    vectors, lengths = v[rows].copy(), c[rows].copy()
    zero_rows: list[int] = []
    if kind == "on_trajectory":
        zero_rows = [int(k) for k in rng.choice(n, size=int(rng.integers(1, 4)), replace=False)]
        vectors[zero_rows], lengths[zero_rows] = 0, 0
    elif kind == "zero_ranges":
        count = max(1, round(n * rng.uniform(0.3, 0.5)))
        zero_rows = [int(k) for k in rng.choice(n, size=count, replace=False)]
        near = np.flatnonzero(c <= e_units) if bounded else np.array([], dtype=np.int64)
        for k in zero_rows:
            if near.size and rng.random() < 0.7:  # within E of the beacon, reporting 0
                j = int(rng.choice(near))
                vectors[k], lengths[k] = v[j], c[j]
            else:  # at the beacon
                vectors[k], lengths[k] = 0, 0
    return _Geometry(vectors, lengths, zero_rows=zero_rows)


def _noise(rng: np.random.Generator, n: int, error_bound: float, lattice: bool) -> FloatArray:
    """Noise within +-E: multiples of E/8 (30 % exactly +-E) or uniform in +-0.999 E."""
    if error_bound == 0:
        return np.zeros(n)
    if not lattice:
        return np.asarray(rng.uniform(-0.999, 0.999, n) * error_bound, dtype=np.float64)
    eighths = rng.integers(-8, 9, n)
    edge = rng.random(n) < 0.3
    eighths[edge] = rng.choice([-8, 8], size=int(edge.sum()))
    return np.asarray(eighths * (error_bound / 8), dtype=np.float64)


def make_instance(case: Case) -> Instance:
    """Build the instance ``case`` names (deterministic)."""
    key = [
        case.seed,
        KINDS.index(case.kind),
        OUTLIER_KINDS.index(case.outlier_kind),
        case.dim,
        MODELS.index(case.model),
    ]
    rng = np.random.default_rng(key)
    dim, kind = case.dim, case.kind
    bounded = case.model == "bounded"
    lattice = not (bounded and kind in ("random", "far", "tiny", "large") and rng.random() < 0.5)
    n = _count(rng)
    fraction = _fraction(rng, case.outlier_kind, n)
    s = _scale(rng, kind, lattice)
    e_units = (
        float(rng.choice([1.0, 2.0]))
        if kind == "zero_ranges"
        else float(rng.choice([0.25, 0.5, 1.0, 2.0]))
    )
    mirror: FloatArray | None = None
    truth: FloatArray
    positions: FloatArray
    distances: FloatArray
    if lattice:
        M, k = _rotation(rng, dim)
        unit = s * k
        error_bound = e_units * unit if bounded else 0.0
        geo = _lattice_geometry(rng, kind, dim, n, bounded, e_units)
        beacon_int = rng.integers(-10 * k, 10 * k + 1, size=dim)
        truth = np.asarray(beacon_int * s, dtype=np.float64)
        positions = np.asarray(truth + (geo.vectors @ M.T) * s, dtype=np.float64)
        distances = np.asarray(geo.lengths * unit, dtype=np.float64)
        if geo.mirror_vector is not None:
            mirror = truth + (M @ geo.mirror_vector) * s
        zero_rows = geo.zero_rows
    else:
        unit = s
        error_bound = e_units * unit
        truth = np.asarray(rng.uniform(-10, 10, dim) * s, dtype=np.float64)
        direction = rng.normal(size=(n, dim))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        positions = truth + direction * rng.uniform(1.0, 25.0, (n, 1)) * s
        zero_rows = []
    if kind == "far":
        shift = np.rint(rng.choice([-1.0, 1.0], dim) * 10 ** rng.uniform(3, 6, dim))
        truth, positions = truth + shift, positions + shift
        if mirror is not None:
            mirror = mirror + shift
    if not lattice:  # after the shift, which rounds float data
        distances = np.asarray(np.linalg.norm(positions - truth, axis=1), dtype=np.float64)
    ranges = np.maximum(distances + _noise(rng, n, error_bound, lattice), 0.0)
    if kind == "duplicated" and lattice:  # the same position reports the same range
        for row in range(n):
            same = np.flatnonzero(np.all(positions == positions[row], axis=1))
            ranges[row] = ranges[same[0]]
    ranges[zero_rows] = 0.0
    if lattice:
        assert np.all(np.abs(ranges - distances) <= error_bound)  # exact arithmetic

    settings = _settings(rng, dim, fraction, unit, error_bound)
    budget = sosbox.Settings(**settings).budget(n)
    rows: tuple[int, ...] = ()
    if case.outlier_kind != "none" and budget > 0:
        count = budget if rng.random() < 0.75 else int(rng.integers(1, budget + 1))
        rows = tuple(sorted(int(r) for r in rng.choice(n, size=count, replace=False)))
        ranges = _outliers(
            rng, case.outlier_kind, ranges, distances, positions, truth, rows, error_bound, unit
        )
    path = "map" if rng.random() < 0.65 else "search"
    box = None
    # A given box (centred or not) for 60 % of the direct searches, 30 % of map_beacon
    # calls (which re-centre it); else the default box.
    pick = rng.random() * (1.0 if path == "search" else 2.0)
    if pick < 0.3 and lattice:
        # Centred on the truth, a power of two of units wide: every midpoint cut
        # passes exactly through the truth, which is then a corner of 2^dim leaves.
        reach = 0.0 if mirror is None else float(np.max(np.abs(mirror - truth))) / unit
        half = 2.0 ** (math.ceil(math.log2(max(reach, 1.0))) + int(rng.integers(0, 4))) * unit
        box = (tuple(map(float, truth - half)), tuple(map(float, truth + half)))
    elif pick < 0.6:
        pts = np.vstack([truth] if mirror is None else [truth, mirror])
        lo = pts.min(axis=0) - rng.uniform(0.5, 30.0, dim) * unit
        hi = pts.max(axis=0) + rng.uniform(0.5, 30.0, dim) * unit
        box = (tuple(map(float, lo)), tuple(map(float, hi)))
    return Instance(
        case=case,
        lattice=lattice,
        positions=np.asarray(positions, dtype=np.float64),
        ranges=np.asarray(ranges, dtype=np.float64),
        truth=np.asarray(truth, dtype=np.float64),
        mirror=None if mirror is None else np.asarray(mirror, dtype=np.float64),
        unit=float(unit),
        error_bound=float(error_bound),
        outlier_rows=rows,
        settings=settings,
        path=path,
        box=box,
    )


def _settings(
    rng: np.random.Generator,
    dim: int,
    fraction: float,
    unit: float,
    error_bound: float,
) -> dict[str, Any]:
    """Search settings: coarse min_size, a mix of backends and splits, guards."""
    if error_bound > 0:
        width = float(rng.choice([0.25, 0.5, 1.0, 2.0])) * error_bound
    else:
        width = float(rng.choice([0.02, 0.05, 0.1, 0.25, 0.5, 1.0])) * unit
    backend = str(rng.choice(["separable", "auto", "batched"], p=[0.4, 0.4, 0.2]))
    settings: dict[str, Any] = {
        "outlier_fraction": fraction,
        "min_size": width**dim,
        "backend": backend,
        "split": str(rng.choice(["quad", "bisect-longest"])),
        "fallback_split": "offset" if rng.random() < 0.5 else None,
        "max_boxes": 20_000,
        "time_budget": None,
    }
    guard = rng.random()
    if guard < 0.12:  # stopped early: the unfinished leaves must still hold the truth
        settings["max_boxes"] = int(rng.choice([5, 20, 60, 200]))
    elif guard < 0.17:
        settings["time_budget"] = float(rng.choice([0.005, 0.02, 0.05]))
    elif guard < 0.25:
        settings["time_budget"] = 5.0
    return settings


def _outliers(
    rng: np.random.Generator,
    outlier_kind: str,
    ranges: FloatArray,
    distances: FloatArray,
    positions: FloatArray,
    truth: FloatArray,
    rows: tuple[int, ...],
    error_bound: float,
    unit: float,
) -> FloatArray:
    """``ranges`` with ``rows`` replaced adversarially."""
    out = ranges.copy()
    idx = np.asarray(rows, dtype=np.int64)
    largest = float(np.max(ranges)) or unit
    if outlier_kind == "decoy":  # a fake beacon all the outliers agree on
        direction = rng.normal(size=truth.size)
        direction /= np.linalg.norm(direction)
        decoy = truth + direction * float(rng.choice([0.3, 1.0, 3.0, 10.0])) * unit
        fake = np.linalg.norm(positions[idx] - decoy, axis=1)
        fake += rng.uniform(-1.0, 1.0, idx.size) * error_bound
        out[idx] = np.maximum(fake, 0.0)
    elif outlier_kind == "random":
        out[idx] = rng.uniform(0.0, 2.0 * largest, idx.size)
    elif outlier_kind == "zero":
        out[idx] = 0.0
    elif outlier_kind == "huge":
        out[idx] = largest * 10 ** rng.uniform(3.0, 6.0, idx.size)
    elif outlier_kind == "band_edge":  # just outside [d - E, d + E]
        for k in idx:
            d = float(distances[k])
            step = str(rng.choice(["ulp", "1e-9", "1e-3"]))
            delta = 0.0 if step == "ulp" else float(step) * unit
            if rng.random() < 0.5 and d - error_bound - delta > 0:
                below = d - error_bound - delta
                out[k] = np.nextafter(below, -np.inf) if step == "ulp" else below
            else:
                above = d + error_bound + delta
                out[k] = np.nextafter(above, np.inf) if step == "ulp" else above
    else:  # pragma: no cover - checked by Case
        raise ValueError(outlier_kind)
    return out


@dataclass
class Outcome:
    """What one instance gave.

    ``failures`` are broken guarantees (must stay empty): the truth or the
    mirror in no leaf or in no cluster hull, a false prune (a leaf holding the
    truth with more certified-inconsistent measurements than outliers), or an
    exception.  ``best_contains`` says whether the best cluster's hull holds
    the truth (not guaranteed); ``best_size`` is that hull's size in
    ``unit^dim`` (None when the paving is empty).
    """

    case: Case
    failures: list[str]
    best_contains: bool
    best_size: float | None
    stop_reason: str
    elapsed: float
    leaves: int

    @property
    def ok(self) -> bool:
        """No broken guarantee."""
        return not self.failures


def _inside(point: FloatArray, lo: Sequence[float], hi: Sequence[float]) -> bool:
    return bool(np.all(np.asarray(lo) <= point) and np.all(point <= np.asarray(hi)))


def search_instance(inst: Instance) -> tuple[SearchResult, bool]:
    """Map ``inst``: its search result and whether the best box contains the truth."""
    settings = dict(inst.settings)
    if inst.path == "map":
        beacon = BeaconData("b", inst.positions, inst.ranges)
        options = MapOptions.create(error_bound=inst.error_bound, box=inst.box, **settings)
        mapped = map_beacon(beacon, options, inst.truth.tolist())
        assert isinstance(mapped, BeaconResult) and mapped.search is not None
        return mapped.search, bool(mapped.contains_truth)
    name = family_name(inst.case.dim, inst.error_bound)
    theta = family_parameters(inst.positions, inst.ranges, inst.error_bound)
    if inst.box is None:
        lo, hi = default_box(inst.positions, inst.ranges, inst.budget, inst.error_bound)
        box: Any = (lo, hi)
    else:
        box = inst.box
    result = sosbox.search(build_family(name), theta, box, **settings)
    best = result.best
    return result, best is not None and _inside(inst.truth, best.lo, best.hi)


def check_result(inst: Instance, result: SearchResult) -> list[str]:
    """The broken guarantees of ``result`` (empty when sound)."""
    failures = []
    points = [("truth", inst.truth)] + ([] if inst.mirror is None else [("mirror", inst.mirror)])
    for name, point in points:
        if not result.contains(point, tol=0.0):
            failures.append(f"{name} {point.tolist()} is in no leaf ({result.n_leaves} leaves)")
            continue
        if not any(_inside(point, c.lo, c.hi) for c in result.clusters):
            failures.append(f"{name} is in a leaf but in no cluster hull")
        holding = np.all((result.leaves_lo <= point) & (point <= result.leaves_hi), axis=1)
        fewest = int(result.leaf_outliers[holding].min())
        if fewest > len(inst.outlier_rows):
            failures.append(
                f"false prune: every leaf holding the {name} has >= {fewest} certified-"
                f"inconsistent measurements, only {len(inst.outlier_rows)} are outliers"
            )
    return failures


def run_instance(inst: Instance) -> Outcome:
    """Map ``inst`` and check it; exceptions become failures."""
    started = time.perf_counter()
    try:
        result, best_contains = search_instance(inst)
    except Exception:
        return Outcome(
            inst.case,
            [f"exception:\n{traceback.format_exc()}"],
            False,
            None,
            "error",
            time.perf_counter() - started,
            0,
        )
    elapsed = time.perf_counter() - started
    best = result.best
    return Outcome(
        case=inst.case,
        failures=check_result(inst, result),
        best_contains=best_contains,
        best_size=None if best is None else best.size / inst.unit**inst.case.dim,
        stop_reason=result.stop_reason,
        elapsed=elapsed,
        leaves=result.n_leaves,
    )
