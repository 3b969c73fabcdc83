"""Every backend side by side: per-test cost, end-to-end search, agreement, memory.

Run ``python benchmarks/bench_backends.py`` (a few minutes) or with ``--quick``
(a smoke run, well under a minute).  Results are printed as markdown tables.

Pairs.  A *pair* is one (box, measurement) positivity problem exactly as the
engine hands it to a backend: the constraint's Gram matrix normalised to the box
and multiplied by the sign the engine picks from the sample values, for the
pairs whose sample values do not already prove consistency.  Measurements are
ranges from random robot positions to a random beacon (30 % outliers, scaled
by 0.3-1.7); boxes have log-uniform widths 0.05-10 m, centred near the beacon.
Templates:

* ``range2d``: ``r^2 = |x - p|^2`` in 2D (separable);
* ``range3d``: the same in 3D (separable);
* ``calrange``: the calibrated range ``(s r - c)^2 = |x - p|^2`` with unknowns
  ``(x, y, s, c)`` and parameters ``(px, py, r)``; the ``s c`` cross term makes
  it non-separable;
* ``hard4d``: random non-separable 5x5 LMIs shifted so that the optimum ``t*``
  is log-uniform in ``+-[1e-5, 1]`` (a stress test of the iterative stage: no
  warm start settles these, every problem needs Newton steps).

Timings are medians of repeats.  The SDP-solver backends loop over pairs in
Python, so at batch 10 000 they are timed on a subsample and extrapolated per
pair (marked ``*``).
"""

from __future__ import annotations

import argparse
import platform
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy

import sosbox
from sosbox.backends.base import Backend
from sosbox.backends.batched import BatchedBackend
from sosbox.backends.clarabel_backend import ClarabelBackend
from sosbox.backends.cvxpy_backend import CvxpyBackend
from sosbox.backends.scs_backend import ScsBackend
from sosbox.backends.separable import SeparableBackend
from sosbox.core.certificate import verify_batch
from sosbox.core.decisions import Status
from sosbox.core.normal_form import normalise, sample_values
from sosbox.core.template import FamilyTemplate
from sosbox.symbolic.quadratic import QuadraticConstraint

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
CLARABEL_OPTIONS: dict[str, Any] = {}
TIGHT_CLARABEL: dict[str, Any] = {
    **CLARABEL_OPTIONS,
    "tol_gap_abs": 1e-10,
    "tol_gap_rel": 1e-10,
    "tol_feas": 1e-10,
    "max_iter": 200,
}
BATCHES = (1, 100, 10_000)


# ----------------------------------------------------------------------------- problems


def range_family(dim: int) -> FamilyTemplate:
    """``r^2 - |x - p|^2 = 0`` in ``dim`` dimensions."""
    xs = sympy.symbols("x y z")[:dim]
    ps = sympy.symbols("px py pz")[:dim]
    r = sympy.Symbol("r")
    expr = r**2 - sum((a - b) ** 2 for a, b in zip(xs, ps, strict=True))
    return QuadraticConstraint(f"range{dim}d", xs, (*ps, r), expr, "eq").template


def calrange_family() -> FamilyTemplate:
    """The calibrated range ``(s r - c)^2 = |x - p|^2`` (unknowns x, y, s, c)."""
    x, y, s, c, px, py, r = sympy.symbols("x y s c px py r")
    expr = (s * r - c) ** 2 - (x - px) ** 2 - (y - py) ** 2
    return QuadraticConstraint("calrange", (x, y, s, c), (px, py, r), expr, "eq").template


@dataclass
class Pairs:
    """Engine-style positivity problems with what verification needs."""

    family: FamilyTemplate
    P: FloatArray
    theta: FloatArray
    lo: FloatArray
    hi: FloatArray
    sign: FloatArray

    def take(self, idx: Any) -> Pairs:
        return Pairs(
            self.family, self.P[idx], self.theta[idx], self.lo[idx], self.hi[idx], self.sign[idx]
        )

    def __len__(self) -> int:
        return int(self.P.shape[0])


def make_pairs(family: FamilyTemplate, count: int, seed: int) -> Pairs:
    """``count`` engine candidates (see the module docstring)."""
    rng = np.random.default_rng(seed)
    calibrated = family.name == "calrange"
    d = 2 if calibrated else family.dim
    chunks: list[Pairs] = []
    total = 0
    while total < count:
        M = 4 * count
        beacon = rng.uniform(0.0, 40.0, (M, d))
        robot = rng.uniform(0.0, 40.0, (M, d))
        dist = np.linalg.norm(beacon - robot, axis=1)
        dist *= np.where(rng.random(M) < 0.3, rng.uniform(0.3, 1.7, M), 1.0)
        width = np.exp(rng.uniform(np.log(0.05), np.log(10.0), (M, 1))) * np.ones((1, d))
        centre = beacon + rng.normal(0.0, 1.0, (M, d)) * width
        lo, hi = centre - width / 2, centre + width / 2
        if calibrated:
            s = rng.uniform(0.95, 1.05, M)
            c = rng.uniform(-0.5, 0.5, M)
            r = (dist + c) / s
            ws = np.exp(rng.uniform(np.log(1e-3), np.log(0.1), M))
            wc = np.exp(rng.uniform(np.log(1e-2), np.log(1.0), M))
            cs = s + rng.normal(0.0, 1.0, M) * ws
            cc = c + rng.normal(0.0, 1.0, M) * wc
            lo = np.column_stack([lo, cs - ws / 2, cc - wc / 2])
            hi = np.column_stack([hi, cs + ws / 2, cc + wc / 2])
        else:
            r = dist
        theta = np.column_stack([robot, r])
        F = family.constraints[0].gram(theta)
        P_u = normalise(F, lo, hi)
        values = sample_values(P_u)
        positive = np.all(values > 0.0, axis=1)
        candidate = positive | np.all(values < 0.0, axis=1)
        sign = np.where(positive, 1.0, -1.0)
        idx = np.flatnonzero(candidate)[: count - total]
        chunks.append(
            Pairs(
                family,
                P_u[idx] * sign[idx, None, None],
                theta[idx],
                lo[idx],
                hi[idx],
                sign[idx],
            )
        )
        total += idx.size
    return Pairs(
        family,
        np.concatenate([c.P for c in chunks]),
        np.concatenate([c.theta for c in chunks]),
        np.concatenate([c.lo for c in chunks]),
        np.concatenate([c.hi for c in chunks]),
        np.concatenate([c.sign for c in chunks]),
    )


def clarabel_optima(P: FloatArray) -> FloatArray:
    """Scaled optimum ``t*`` of every problem by Clarabel at tight tolerances (nan: failed)."""
    n = P.shape[-1] - 1
    solver = ClarabelBackend(n, TIGHT_CLARABEL)
    out = np.full(P.shape[0], np.nan)
    for k in range(P.shape[0]):
        s = float(np.abs(P[k]).max())
        if s > 0.0:
            ok, _, t = solver._solve(P[k] / s)
            if ok:
                out[k] = t
    return out


def hard_problems(count: int, seed: int) -> tuple[FloatArray, FloatArray]:
    """Random 5x5 LMIs whose scaled optimum is log-uniform in +-[1e-5, 1] (and that optimum)."""
    rng = np.random.default_rng(seed)
    m = 5
    A = rng.standard_normal((count, m, m))
    P = 0.5 * (A + A.transpose(0, 2, 1))
    t0 = clarabel_optima(P) * np.abs(P).reshape(count, -1).max(axis=1)
    keep = np.isfinite(t0)
    P, t0 = P[keep], t0[keep]
    tau = rng.choice([-1.0, 1.0], P.shape[0]) * 10.0 ** rng.uniform(-5.0, 0.0, P.shape[0])
    P = P + (tau - t0)[:, None, None] * np.eye(m)
    return P, tau / np.abs(P).reshape(P.shape[0], -1).max(axis=1)


# ----------------------------------------------------------------------------- timing


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn`` over ``repeats`` calls (after one warm-up call)."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def separable_with_verification(pairs: Pairs) -> Callable[[], object]:
    """Closed-form decisions plus margin verification of every certificate."""
    backend = SeparableBackend()
    constraint = pairs.family.constraints[0]
    F = constraint.gram(pairs.theta)

    def run() -> object:
        d = backend.decide(pairs.P)
        rows = np.flatnonzero(d.status == Status.INCONSISTENT)
        return verify_batch(
            constraint,
            pairs.theta[rows],
            pairs.lo[rows],
            pairs.hi[rows],
            pairs.sign[rows],
            d.sigma[rows],
            d.eps[rows],
            F=F[rows],
        )

    return run


def per_pair_cost(
    make: Callable[[Pairs], Callable[[], object]],
    pairs: Pairs,
    batch: int,
    cap: int | None,
    repeats: int,
) -> tuple[float, bool]:
    """Microseconds per pair at ``batch``; ``cap`` subsamples slow backends (extrapolated)."""
    if batch == 1:
        singles = [make(pairs.take(slice(k, k + 1))) for k in range(min(repeats * 10, 50))]
        make(pairs.take(slice(len(pairs) - 1, len(pairs))))()  # warm-up on another pair
        times = []
        for fn in singles:  # first call on each pair: no solver warm start helps
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return statistics.median(times) * 1e6, False
    size = batch if cap is None else min(batch, cap)
    fn = make(pairs.take(slice(0, size)))
    reps = repeats if size >= 1000 or cap is None else max(1, repeats // 2)
    return median_time(fn, reps) / size * 1e6, size < batch


def decider(backend: Backend) -> Callable[[Pairs], Callable[[], object]]:
    def make(pairs: Pairs) -> Callable[[], object]:
        return lambda: backend.decide(pairs.P)

    return make


def cost_table(quick: bool) -> list[str]:
    """Per-test cost of every backend at batch sizes 1, 100, 10 000."""
    repeats = 3 if quick else 7
    caps = {"clarabel": 300 if quick else 2000, "scs": 30 if quick else 200}
    caps["cvxpy"] = caps["scs"]
    lines = [
        "| template | backend | batch 1 | batch 100 | batch 10 000 | ratio at 10 000 |",
        "|---|---|---:|---:|---:|---:|",
    ]
    families = [range_family(2), range_family(3), calrange_family()]
    for family in families:
        n = family.dim
        pairs = make_pairs(family, BATCHES[-1], seed=11 + n)
        rows: list[tuple[str, list[tuple[float, bool]]]] = []
        makers: list[tuple[str, Callable[[Pairs], Callable[[], object]], int | None]] = []
        if family.separable:
            makers.append(("separable", decider(SeparableBackend()), None))
            makers.append(("separable + verify", separable_with_verification, None))
        makers += [
            ("batched", decider(BatchedBackend(n)), None),
            ("clarabel", decider(ClarabelBackend(n, CLARABEL_OPTIONS)), caps["clarabel"]),
            ("scs", decider(ScsBackend(n, {})), caps["scs"]),
            ("cvxpy (Parameters, Clarabel)", decider(CvxpyBackend(n, {})), caps["cvxpy"]),
        ]
        for name, make, cap in makers:
            costs = [per_pair_cost(make, pairs, b, cap, repeats) for b in BATCHES]
            rows.append((name, costs))
        reference = "separable" if family.separable else "batched"
        ref_cost = dict(rows)[reference][-1][0]
        for name, costs in rows:
            cells = [f"{c:,.3g}{'*' if ex else ''}" for c, ex in costs]
            ratio = costs[-1][0] / ref_cost
            lines.append(
                f"| {family.name} | {name} | {' | '.join(cells)} | {ratio:,.3g}x {reference} |"
            )
        print("\n".join(lines[-len(rows) :]), flush=True)
    # The stress set: only the iterative stage.
    P, _ = hard_problems(600 if quick else 10_000, seed=5)
    hard = Pairs(
        calrange_family(), P, np.zeros((len(P), 3)), np.zeros((len(P), 4)), np.ones((len(P), 4)),
        np.ones(len(P)),
    )  # fmt: skip
    costs_b = [per_pair_cost(decider(BatchedBackend(4)), hard, b, None, repeats) for b in (1, 100)]
    costs_b.append(
        (median_time(lambda: BatchedBackend(4).decide(P), repeats) / len(P) * 1e6, False)
    )
    costs_c = [
        per_pair_cost(decider(ClarabelBackend(4, CLARABEL_OPTIONS)), hard, b, caps["clarabel"], 1)
        for b in BATCHES
    ]
    for name, costs in (("batched", costs_b), ("clarabel", costs_c)):
        cells = [f"{c:,.3g}{'*' if ex else ''}" for c, ex in costs]
        lines.append(
            f"| hard4d ({len(P)} pairs) | {name} | {' | '.join(cells)} | "
            f"{costs[-1][0] / costs_b[-1][0]:,.3g}x batched |"
        )
    print("\n".join(lines[-2:]), flush=True)
    return lines


# ----------------------------------------------------------------------------- agreement


def agreement(quick: bool) -> list[str]:
    """Verdict differences between backends on the same pairs."""
    count = 2_000 if quick else 10_000
    lines = [
        "| template | pairs | comparison | differ | wrong INCONSISTENT | undecided | note |",
        "|---|---:|---|---:|---:|---:|---|",
    ]
    for dim in (2, 3):
        family = range_family(dim)
        pairs = make_pairs(family, count, seed=101 + dim)
        d_lo, d_hi = _distance_range(pairs)
        truth = (pairs.theta[:, -1] < d_lo) | (pairs.theta[:, -1] > d_hi)
        for name, backend, sub in (
            ("separable", SeparableBackend(), count),
            ("batched", BatchedBackend(dim), count),
            ("clarabel", ClarabelBackend(dim, CLARABEL_OPTIONS), count // 5),
        ):
            part = pairs.take(slice(0, sub))
            d = backend.decide(part.P)
            inc = d.status == Status.INCONSISTENT
            ok = _verified(part, d.sigma, d.eps, inc)
            wrong = int(np.sum(inc & ~truth[:sub]))
            differ = int(np.sum(inc != truth[:sub]))
            lines.append(
                f"| {family.name} | {sub} | {name} vs geometry (r outside [d_min, d_max]) | "
                f"{differ} | {wrong} | {int(np.sum(d.status == Status.UNDECIDED))} | "
                f"certificates rejected by verify_batch: {int(inc.sum() - ok.sum())} |"
            )
    family = calrange_family()
    pairs = make_pairs(family, count, seed=107)
    t_star = clarabel_optima(pairs.P)
    lines += _against_clarabel("calrange", pairs, BatchedBackend(4), t_star)
    lines += _against_clarabel(
        "calrange", pairs, ClarabelBackend(4, CLARABEL_OPTIONS), t_star, label="clarabel (default)"
    )
    P, tau = hard_problems(600 if quick else 5_000, seed=9)
    hard = Pairs(family, P, np.zeros((len(P), 3)), np.zeros((len(P), 4)), np.ones((len(P), 4)),
                 np.ones(len(P)))  # fmt: skip
    lines += _against_clarabel("hard4d", hard, BatchedBackend(4), tau, verify=False)
    print("\n".join(lines), flush=True)
    return lines


def _distance_range(pairs: Pairs) -> tuple[FloatArray, FloatArray]:
    """Plain geometry: nearest and farthest distance from the robot to the box."""
    p = pairs.theta[:, :-1]
    nearest = np.clip(p, pairs.lo, pairs.hi)
    farthest = np.where(np.abs(p - pairs.lo) > np.abs(p - pairs.hi), pairs.lo, pairs.hi)
    return np.linalg.norm(p - nearest, axis=1), np.linalg.norm(p - farthest, axis=1)


def _verified(pairs: Pairs, sigma: FloatArray, eps: FloatArray, inc: Any) -> Any:
    rows = np.flatnonzero(inc)
    return verify_batch(
        pairs.family.constraints[0],
        pairs.theta[rows],
        pairs.lo[rows],
        pairs.hi[rows],
        pairs.sign[rows],
        sigma[rows],
        eps[rows],
    )


def _against_clarabel(
    name: str,
    pairs: Pairs,
    backend: Backend,
    t_star: FloatArray,
    label: str = "batched",
    verify: bool = True,
) -> list[str]:
    d = backend.decide(pairs.P)
    inc = d.status == Status.INCONSISTENT
    decided = d.status != Status.UNDECIDED
    known = np.isfinite(t_star)
    differ = decided & known & (inc != (t_star > 0.0))
    wrong = inc & known & (t_star <= -1e-6)
    worst = float(np.max(np.abs(t_star[differ]))) if differ.any() else 0.0
    far = differ & (np.abs(t_star) > 1e-6)
    rejected = int(inc.sum() - _verified(pairs, d.sigma, d.eps, inc).sum()) if verify else 0
    note = (
        f"max clarabel abs(t*) among differing: {worst:.1e}; differing with abs(t*) > 1e-6: "
        f"{int(far.sum())}; clarabel failed: {int((~known).sum())}"
    )
    if verify:
        note += f"; certificates rejected by verify_batch: {rejected}"
    return [
        f"| {name} | {len(pairs)} | {label} vs clarabel (tight, t* > 0) | {int(differ.sum())} | "
        f"{int(wrong.sum())} (t* <= -1e-6) | {int((d.status == Status.UNDECIDED).sum())} | "
        f"{note} |"
    ]


# ----------------------------------------------------------------------------- search


def search_table(quick: bool) -> list[str]:
    """End-to-end ``sosbox.search`` on one calibrated-range problem, every backend."""
    family = calrange_family()
    rng = np.random.default_rng(5)
    truth = np.array([12.3, 7.7, 1.02, 0.3])
    N = 12 if quick else 30
    robots = rng.uniform(0.0, 25.0, (N, 2))
    r = (np.linalg.norm(truth[:2] - robots, axis=1) + truth[3]) / truth[2]
    params = np.column_stack([robots, r])
    box = ([5.0, 0.0, 0.9, -1.0], [20.0, 15.0, 1.1, 1.0])
    min_size = 1e-2 if quick else 1e-3
    lines = [
        f"calibrated range, truth (x, y, s, c) = {tuple(truth.tolist())}, {N} noise-free ranges, "
        f"box {box}, min_size {min_size:g} (product of the 4 widths)",
        "",
        "| backend | seconds | tests | solves | undecided | certificates | rejected | leaves | "
        "contains truth |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    print("\n".join(lines), flush=True)
    backends: list[tuple[str, dict[str, Any]]] = [
        ("auto", {}),
        ("batched", {}),
        ("clarabel", CLARABEL_OPTIONS),
        ("scs", {}),
        ("cvxpy", {}),
    ]
    for name, opts in backends:
        start = time.perf_counter()
        res = sosbox.search(family, params, box, backend=name, backend_options=opts,
                            min_size=min_size)  # fmt: skip
        elapsed = time.perf_counter() - start
        st = res.stats
        lines.append(
            f"| {name} | {elapsed:.2f} | {st.tests} | {st.solves} | {st.undecided} | "
            f"{st.certificates} | {st.certificates_rejected} | {res.n_leaves} | "
            f"{res.contains(truth)} |"
        )
        print(lines[-1], flush=True)
    return lines


# ----------------------------------------------------------------------------- memory


def memory_child(count: int) -> None:
    """Decide ``count`` calrange pairs in one call; print seconds and peak RSS (MB)."""
    base = make_pairs(calrange_family(), 10_000, seed=23).P
    reps = -(-count // base.shape[0])
    P = np.tile(base, (reps, 1, 1))[:count]
    backend = BatchedBackend(4)  # chunk_size 50 000 by default
    start = time.perf_counter()
    d = backend.decide(P)
    elapsed = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    counts = {s.name: int(np.sum(d.status == s)) for s in Status}
    print(f"{count} {elapsed:.3f} {peak:.1f} {counts}")


def memory_table(quick: bool) -> list[str]:
    count = 100_000 if quick else 1_000_000
    out = subprocess.run(
        [sys.executable, __file__, "--memory-child", str(count)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split(maxsplit=3)
    n, seconds, peak, counts = int(out[0]), float(out[1]), float(out[2]), out[3].strip()
    input_mb = n * 25 * 8 / 2**20
    lines = [
        f"{n:,} calrange pairs in one `decide` call (input {input_mb:.0f} MB, chunks of 50 000): "
        f"{seconds:.2f} s ({seconds / n * 1e6:.2f} us/pair), peak RSS {peak:.0f} MB "
        f"(limit 2048 MB) - verdicts {counts}",
    ]
    print(lines[0], flush=True)
    return lines


# ----------------------------------------------------------------------------- main


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke run (small sizes)")
    parser.add_argument("--memory-child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        memory_child(args.memory_child)
        return
    import clarabel
    import cvxpy
    import scs

    print(
        f"# sosbox backend benchmark{' (--quick)' if args.quick else ''}\n\n"
        f"python {platform.python_version()}, numpy {np.__version__}, clarabel "
        f"{clarabel.__version__}, scs {scs.__version__}, cvxpy {cvxpy.__version__}, "
        f"{platform.machine()} ({len(__import__('os').sched_getaffinity(0))} cores)\n"
    )
    print("## Per-test cost (microseconds per pair; * = subsample, extrapolated)\n", flush=True)
    print(
        "| template | backend | batch 1 | batch 100 | batch 10 000 | ratio at 10 000 |\n"
        "|---|---|---:|---:|---:|---:|",
        flush=True,
    )
    cost_table(args.quick)
    print("\n## Agreement\n", flush=True)
    agreement(args.quick)
    print("\n## End-to-end search\n", flush=True)
    search_table(args.quick)
    print("\n## Memory\n", flush=True)
    memory_table(args.quick)


if __name__ == "__main__":
    main()
