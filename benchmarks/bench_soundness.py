"""Soundness sweep: no false prunes on near-tie (box, range) pairs, checked exactly.

    .venv/bin/python benchmarks/bench_soundness.py                # the full sweep
    .venv/bin/python benchmarks/bench_soundness.py --pairs 100000 --clarabel-pairs 10000 \\
        --scs-pairs 1000                                          # about 30 s
    .venv/bin/python benchmarks/bench_soundness.py --scale -270   # the same, times 2^-270

Every range family (``range2d``, ``range3d``, ``range2d-bounded``,
``range3d-bounded``) gets near-tie pairs from ``tests/support/near_tie_pairs.py`` (the
generator and checker of the fast test tier ``tests/backends/test_near_ties.py``):
boxes 1e-9..1e2 wide at offsets up to 1e6, ranges (or the bounded families'
outer / inner radii ``r + e``, ``r - e``) with ``R^2 = d^2 (1 + delta)``,
``d = d_min`` or ``d_max``, ``delta`` log-uniform in +-[1e-12, 1e-3].  Each
backend runs the engine's own per-pair pipeline (``SearchContext.test_pairs``:
normalisation, sample-sign check, ``backend.decide``, certificate
verification) on the first ``--pairs`` (separable, batched),
``--clarabel-pairs`` or ``--scs-pairs`` pairs of the family (defaults
10^6, 10^5, 10^4 per family).  The answer of every pair is computed exactly
(rational arithmetic on the float data: scaled Python integers, cross-checked
against :class:`fractions.Fraction` on a sample, and every false prune is
confirmed with Fraction).

Columns: ``pairs``; ``certified`` (the pipeline certified the measurement
inconsistent with the box: a verified certificate); ``geometric`` (exactly
inconsistent); ``undecided`` (exactly inconsistent but not certified: sound,
only a missed prune); ``rejected`` (certificates proposed by the backend that
failed verification); ``FALSE PRUNES`` (certified although the measurement is
exactly consistent with the box: must be 0); ``seconds`` (the pipeline only);
``worst miss`` (the largest exact margin ``|R^2 - d^2|`` of an undecided pair,
in units of ``u |data|^2``, ``u = 2^-53`` and ``|data|`` the pair's largest
coordinate or radius: how close to its rounding limit a backend decides).
The exit status is 1 if any false prune was found; the first ones are printed
as reproducers (float.hex data).

Time on a 2-core machine (shared with other jobs): the default full sweep took
3 min 11 s wall and 0.8 GB peak memory.  Per family: separable 0.6-3.3 s and
batched 1.9-6.5 s per 10^6 pairs, clarabel 3-24 s per 10^5, scs 8-45 s per
10^4, the exact geometry 3.5-11 s per 10^6 (the 3D bounded family is the
slowest everywhere).

``--scale K`` multiplies every instance by ``2**K`` (exact: a power of two);
the exact answers do not change, so a scaled run tests the pipeline's
rounding bounds far from unit scale (``K = -270`` puts the squared data below
1e-150).  ``--verify exact`` verifies with rational arithmetic (about 0.2 ms per certificate).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "support"))

from near_tie_pairs import (
    FAMILY_NAMES,
    UNIT_ROUNDOFF,
    Audit,
    ExactGeometry,
    NearTiePairs,
    audit,
    exact_inconsistent,
    exact_inconsistent_fraction,
    near_tie_pairs,
    run_pipeline,
)

BACKENDS = ("separable", "batched", "clarabel", "scs")
SEED = 20250611


def _count(text: str) -> int:
    value = float(text)
    if not value >= 0 or value != int(value):
        raise argparse.ArgumentTypeError(f"not a pair count: {text!r}")
    return int(value)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument(
        "--pairs", type=_count, default=1_000_000, help="per family, separable and batched"
    )
    parser.add_argument("--clarabel-pairs", type=_count, default=100_000, help="per family")
    parser.add_argument("--scs-pairs", type=_count, default=10_000, help="per family")
    parser.add_argument("--families", nargs="+", choices=FAMILY_NAMES, default=list(FAMILY_NAMES))
    parser.add_argument("--backends", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument(
        "--scale", type=int, default=0, metavar="K", help="multiply every instance by 2**K"
    )
    parser.add_argument("--verify", choices=("margin", "exact"), default="margin")
    parser.add_argument(
        "--fraction-sample",
        type=_count,
        default=2_000,
        help="pairs per family whose fast exact answer is cross-checked with Fraction",
    )
    parser.add_argument("--show", type=int, default=5, help="false prunes printed per row")
    return parser.parse_args(argv)


def counts(args: argparse.Namespace) -> dict[str, int]:
    return {
        "separable": args.pairs,
        "batched": args.pairs,
        "clarabel": args.clarabel_pairs,
        "scs": args.scs_pairs,
    }


def cross_check(pairs: NearTiePairs, geometry: ExactGeometry, sample: int, seed: int) -> int:
    """Compare the fast exact answers with Fraction on ``sample`` pairs; return the count."""
    if sample == 0 or len(pairs) == 0:
        return 0
    rng = np.random.default_rng(seed)
    # Half at random, half the closest calls (smallest |margin| relative to the data).
    closest = np.argsort(np.abs(geometry.relative))[: sample // 2]
    rows = np.unique(np.concatenate([closest, rng.integers(0, len(pairs), sample - closest.size)]))
    reference = exact_inconsistent_fraction(pairs, rows)
    bad = np.flatnonzero(reference != geometry.inconsistent[rows])
    if bad.size:
        raise AssertionError(f"fast exact geometry disagrees with Fraction at rows {rows[bad][:5]}")
    return int(rows.size)


def reproducer(pairs: NearTiePairs, row: int, backend: str) -> str:
    def hexes(values: np.ndarray) -> str:
        return "[" + ", ".join(f"float.fromhex({float(v).hex()!r})" for v in values) + "]"

    return (
        f"    family={pairs.family!r} backend={backend!r} row={row}\n"
        f"    lo={hexes(pairs.lo[row])}\n"
        f"    hi={hexes(pairs.hi[row])}\n"
        f"    theta={hexes(pairs.theta[row])}\n"
        f"    (lo={pairs.lo[row].tolist()}, hi={pairs.hi[row].tolist()}, "
        f"theta={pairs.theta[row].tolist()})"
    )


def worst_miss(geometry: ExactGeometry, certified: np.ndarray) -> float:
    """The largest margin of an undecided pair, in unit roundoffs of the data squared."""
    missed = geometry.inconsistent & ~certified
    if not missed.any():
        return 0.0
    return float(np.nanmax(geometry.relative[missed]) / UNIT_ROUNDOFF)


def table(rows: list[Audit], worst: list[float]) -> str:
    head = (
        "| family | backend | pairs | certified | geometric | undecided | rejected "
        "| FALSE PRUNES | seconds | worst miss |"
    )
    lines = [head, "|" + "---|" * 10]
    for i, a in enumerate(rows):
        lines.append(
            f"| {a.family} | {a.backend} | {a.pairs:,} | {a.certified:,} | {a.geometric:,} "
            f"| {a.undecided:,} | {a.stats.get('certificates_rejected', 0):,} "
            f"| {a.false_prunes.size} | {a.seconds:.2f} | {worst[i]:.3g} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    wanted = {b: c for b, c in counts(args).items() if b in args.backends and c > 0}
    started = time.perf_counter()
    print(
        f"# soundness sweep: seed {args.seed}, scale 2^{args.scale}, verify {args.verify}, "
        f"pairs per family {wanted}",
        flush=True,
    )
    results: list[Audit] = []
    worst: list[float] = []
    for family in args.families:
        size = max(wanted.values(), default=0)
        t0 = time.perf_counter()
        pairs = near_tie_pairs(family, size, args.seed, scale_exp=args.scale)
        geometry = exact_inconsistent(pairs)
        checked = cross_check(pairs, geometry, min(args.fraction_sample, size), args.seed)
        print(
            f"{family}: {size:,} pairs generated and decided exactly in "
            f"{time.perf_counter() - t0:.1f} s ({checked} cross-checked with Fraction)",
            flush=True,
        )
        for backend, count in wanted.items():
            sub = pairs.take(np.arange(count))
            sub_geometry = geometry.prefix(count)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # overflow at huge --scale
                result = run_pipeline(sub, backend, verify=args.verify)
            row = audit(sub, sub_geometry, result, backend)
            results.append(row)
            worst.append(worst_miss(sub_geometry, result.certified))
            print(
                f"  {backend}: {row.certified:,} certified, {row.undecided:,} undecided, "
                f"{row.false_prunes.size} false prunes, {row.seconds:.1f} s",
                flush=True,
            )
            for k in row.false_prunes[: args.show]:
                print("  FALSE PRUNE:\n" + reproducer(sub, int(k), backend), flush=True)
    print()
    print(table(results, worst))
    total = sum(a.false_prunes.size for a in results)
    print(f"\n{total} false prunes; {time.perf_counter() - started:.0f} s in all")
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
