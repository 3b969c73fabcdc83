"""Containment sweep: the true beacon is always inside the returned paving.

    .venv/bin/python benchmarks/bench_containment.py              # the full sweep, 2304 instances
    .venv/bin/python benchmarks/bench_containment.py --seeds 1    # 192 instances, about 7 s
    .venv/bin/python benchmarks/bench_containment.py --jobs 2     # two worker processes
    .venv/bin/python benchmarks/bench_containment.py --case collinear/decoy/2/exact/3
                                                                  # one instance, in detail

Every combination of instance kind (``random``, ``collinear`` (coplanar in 3D:
the mirror image of the beacon must be contained too), ``on_trajectory``
(robot positions at the beacon, range 0), ``duplicated``, ``zero_ranges``,
``far`` (offset 1e3..1e6), ``tiny`` (units 2^-20 ~ 1e-6) and ``large`` (1e4)),
outlier kind (``none``, ``decoy``: every outlier agrees on one fake beacon,
``random``, ``zero``, ``huge``, ``band_edge``: just outside ``r +- E``),
dimension (2, 3) and model (``exact`` ranges, ``bounded`` error within ``+-E``)
is built once per seed by ``plugins/sosbox-range/tests/support/adversarial_instances.py``
(the generator of the fast test tier ``tests/test_containment_sweep.py``):
8..60 measurements, up to ``floor(f N)`` of them outliers for
``f in {0, 0.1, 0.2, 0.3}``, coarse ``min_size`` (0.02..1 lattice units, or
0.25..2 E, per axis), backends separable / auto / batched, split quad or
bisect-longest, with or without the offset fallback split, mapped through
``map_beacon`` (which re-centres far data) or ``sosbox.search`` directly, on
the default box, a given box, or a box centred on the truth (so that every
midpoint cut passes through it).  About 1 in 10 instances is stopped by a
guard (``max_boxes`` 5..200 or ``time_budget`` 5..50 ms): its unfinished
leaves count, and must contain the truth too.

The data are exact (see the generator's docstring: integer-length lattice
vectors, dyadic noise up to exactly ``+-E``), so the truth is exactly
consistent with every inlier and containment is checked with ``tol = 0``.

Columns: ``instances``; ``FAILURES`` (must be 0): the truth (or mirror) in no
leaf, in no cluster hull, a false prune (every leaf holding the truth has more
certified-inconsistent measurements than there are outliers), or an
exception; ``best∋truth``: how often the best cluster's hull contains the
truth (not guaranteed: a decoy, a mirror image or a guard can win);
``median size``: the best hull's area / volume in lattice units^dim (the
length unit of the instance); ``guarded``: instances stopped by a guard;
``seconds``: mapping time.  Exit status 1 on any failure, with reproducers
(the case label for ``--case``, the settings and the data as hex floats).

Time on a 2-core machine (shared with other jobs), one process: the default
sweep took 1 min 25 s wall (about 37 ms per instance; 7 s for the 192
instances of ``--seeds 1``).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "plugins/sosbox-range/tests/support"))

from adversarial_instances import (
    DIMS,
    KINDS,
    MODELS,
    OUTLIER_KINDS,
    Case,
    Outcome,
    make_instance,
    parse_case,
    run_instance,
    sweep_cases,
)

SEEDS = 12


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument(
        "--seeds", type=int, default=SEEDS, help=f"seeds per combination (default {SEEDS})"
    )
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    parser.add_argument("--outliers", nargs="+", choices=OUTLIER_KINDS, default=list(OUTLIER_KINDS))
    parser.add_argument("--dims", nargs="+", type=int, choices=DIMS, default=list(DIMS))
    parser.add_argument("--models", nargs="+", choices=MODELS, default=list(MODELS))
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--case", help="run one case (kind/outliers/dim/model/seed) verbosely")
    parser.add_argument("--show", type=int, default=5, help="failures printed in full")
    return parser.parse_args(argv)


def run_case(case: Case) -> Outcome:
    return run_instance(make_instance(case))


def run_all(cases: Sequence[Case], jobs: int) -> Iterable[Outcome]:
    if jobs <= 1:
        yield from map(run_case, cases)
        return
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        yield from pool.imap(run_case, cases, chunksize=4)


def _percent(part: int, whole: int) -> str:
    return f"{100 * part / whole:.0f} %" if whole else "-"


def _median(values: list[float]) -> str:
    return f"{statistics.median(values):.3g}" if values else "-"


def table(outcomes: Sequence[Outcome], key: str) -> str:
    """Markdown table of the outcomes grouped by ``key`` (``kind`` or ``dim``)."""
    groups: dict[tuple[str, str], list[Outcome]] = defaultdict(list)
    for o in outcomes:
        c = o.case
        row = (c.kind, c.outlier_kind) if key == "kind" else (f"{c.dim}D", c.model)
        groups[row].append(o)
    heads = ("kind", "outliers") if key == "kind" else ("dim", "model")
    lines = [
        f"| {heads[0]} | {heads[1]} | instances | FAILURES | best∋truth | median size "
        "| guarded | seconds |",
        "|" + "---|" * 8,
    ]

    def line(a: str, b: str, group: Sequence[Outcome]) -> str:
        fails = sum(not o.ok for o in group)
        best = sum(o.best_contains for o in group)
        sizes = [o.best_size for o in group if o.best_size is not None]
        guarded = sum(o.stop_reason in ("max_boxes", "time_budget") for o in group)
        seconds = sum(o.elapsed for o in group)
        return (
            f"| {a} | {b} | {len(group)} | {fails} | {_percent(best, len(group))} "
            f"| {_median(sizes)} | {guarded} | {seconds:.1f} |"
        )

    for (a, b), group in groups.items():
        lines.append(line(a, b, group))
    lines.append(line("**all**", "", outcomes))
    return "\n".join(lines)


def reproduce(label: str) -> int:
    inst = make_instance(parse_case(label))
    print(inst.describe())
    out = run_instance(inst)
    print(
        f"stop_reason={out.stop_reason} leaves={out.leaves} best_contains={out.best_contains} "
        f"best_size={out.best_size} elapsed={out.elapsed:.3f} s"
    )
    for f in out.failures:
        print("FAILURE:", f)
    return 0 if out.ok else 1


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.case:
        return reproduce(args.case)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    cases = sweep_cases(seeds, args.kinds, args.outliers, args.dims, args.models)
    print(
        f"# containment sweep: {len(cases)} instances (seeds {seeds.start}..{seeds.stop - 1}), "
        f"{args.jobs} process(es)",
        flush=True,
    )
    started = time.perf_counter()
    outcomes: list[Outcome] = []
    for k, outcome in enumerate(run_all(cases, args.jobs), 1):
        outcomes.append(outcome)
        if not outcome.ok:
            print(f"FAILURE {outcome.case.label}: {outcome.failures[0][:300]}", flush=True)
        if k % 250 == 0:
            print(f"  {k}/{len(cases)} in {time.perf_counter() - started:.0f} s", flush=True)
    wall = time.perf_counter() - started
    print()
    print(table(outcomes, "kind"))
    print()
    print(table(outcomes, "dim"))
    failed = [o for o in outcomes if not o.ok]
    print(
        f"\n{len(outcomes)} instances, {len(failed)} containment failure(s), "
        f"wall {wall:.1f} s, mapping {sum(o.elapsed for o in outcomes):.1f} s"
    )
    if not failed:
        return 0
    print("\nREPRODUCERS (run one with --case LABEL):")
    for o in failed[: args.show]:
        print("\n" + make_instance(o.case).describe())
        for f in o.failures:
            print("  FAILURE:", f)
        print(f"  .venv/bin/python benchmarks/bench_containment.py --case {o.case.label}")
    for o in failed[args.show :]:
        print(f"  also {o.case.label}: {o.failures[0][:200]}")
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
