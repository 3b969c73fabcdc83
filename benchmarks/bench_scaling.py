"""How one sosbox search scales: time and peak memory against N, min size, outliers, dimension.

    python benchmarks/bench_scaling.py [--quick] [--repeat 3] [--timeout 150]

The default run takes about 3 minutes on the 2-core machine (10^6 ranges
take about 30 s a search); ``--quick`` runs a reduced grid (N up to 10^4,
min size down to 1e-3, two outlier fractions, 2D and 3D at 10^3 ranges, one
round, timeout 20 s) in about 15 seconds.

Every measurement is one ``search_beacon`` call (``BoundedError(4)``) in a
fresh Python process (this script with ``--worker``).  The worker first runs
a warm-up search (30 ranges, min size 1: it loads the lazily imported
modules), then the measured one, and reports the wall time of the call
(default box, parameters, search, clusters), ``result.elapsed`` (the search
alone), ``result.stats`` (boxes evaluated, tests) and its peak RSS before
the measured search (imports, data, warm-up).  The parent reads the
worker's peak RSS from ``os.wait4`` (``ru_maxrss`` of that one child: the
whole process, interpreter, imports, data and search), which also works for
a worker that is killed; no tracemalloc.  Each worker runs under an
address-space limit (``RLIMIT_AS``, ``--memory-limit`` GB, default 4) and a
timeout (``--timeout`` s): a measurement that runs out of memory or time is
printed as such in its row, and neither it nor the larger points of its
sweep are run again.  Grid points are measured in interleaved rounds (every
point once, then again, ...); a time is the median over ``--repeat`` rounds
(minimum in brackets), with the range of the 1-minute load average
(``os.getloadavg()``) over its runs beside it.

Sweeps:

1. N ranges (10^2 ... 10^6): one synthetic 2D beacon (seeded numpy
   generator): robot positions along a Lissajous path of about 60 x 50 m,
   ranges = distance + uniform noise within +-E (E = 4 m), 5 % outliers
   (ranges E + 1 to 25 m too long); sosbox tolerates 10 %, min size 0.01 m^2.
2. min size (1e-1 ... 1e-4 m^2): Plaza1 beacon 0 (902 ranges), outliers 0.1.
3. outlier fraction tolerated (0, 0.05, 0.1, 0.2): the synthetic 2D beacon
   with 10^3 ranges and half that fraction injected as outliers, min size 0.01.
4. dimension: the synthetic beacon in 2D and in 3D (the path climbing 0-12 m),
   10^3 and 10^4 ranges, 5 % outliers injected, 10 % tolerated, leaves down to
   0.1 m wide (min size 0.01 m^2, 0.001 m^3).

Fitted exponents (least squares on log-log over the finished points, and
over the last three of them, where fixed costs matter least; a target is
judged on the larger): wall time ~ N^a (sweep 1); boxes evaluated ~ (1/leaf
area)^b (sweep 2, leaf area = the median area of the resolved leaves; the
fit against 1/min_size is printed beside it).  Targets: a <= 1.1; b <= 0.6;
peak RSS <= 1 GB for Plaza1 beacon 0 at min size 1e-4 and for the beacon
with 10^6 ranges.

Exit status 1 if a search fails with an error (not a timeout or out of
memory), or if a synthetic beacon's true position (it violates only the
injected outliers, fewer than tolerated) lies outside the union of its
surviving leaves; else 0.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

E = 4.0
SEED = 2026
BEACON_2D = (5.0, -8.0)
BEACON_3D = (5.0, -8.0, 3.0)
#: min_size of leaves 0.1 m wide, by dimension.
MIN_SIZE_0_1M = {2: 0.01, 3: 0.001}

failures: list[str] = []
verdicts: list[tuple[str, bool, str]] = []


# --------------------------------------------------------------------------- worker


def synthetic(n: int, dim: int, injected: float, seed: int = SEED) -> tuple[Any, Any, Any]:
    """Positions, ranges and true position of a seeded synthetic beacon."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    path = [30.0 * np.sin(2 * np.pi * 3 * t), 25.0 * np.sin(2 * np.pi * 2 * t + 0.5)]
    if dim == 3:
        path.append(12.0 * (0.5 - 0.5 * np.cos(2 * np.pi * 5 * t)))
    pos = np.column_stack(path) + rng.normal(0.0, 0.01, (n, dim))
    truth = np.asarray(BEACON_2D if dim == 2 else BEACON_3D)
    d = np.linalg.norm(pos - truth, axis=1)
    ranges = d + rng.uniform(-E, E, n)
    bad = rng.choice(n, math.floor(injected * n), replace=False)
    ranges[bad] = d[bad] + rng.uniform(E + 1.0, 25.0, bad.size)
    return pos, ranges, truth


def worker(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one search as ``spec`` says; the figures the parent prints."""
    from sosbox.plugin_api import LEAF_KINDS
    from sosbox_range import BeaconData, MapOptions, load_measurements, search_beacon
    from sosbox_range.io.measurements import plaza1
    from sosbox_range.models.range_models import BoundedError

    if spec["data"] == "plaza1":
        beacon = load_measurements(plaza1().ranges).beacon(spec["beacon"])
        truth = None
    else:
        pos, ranges, truth = synthetic(spec["n"], spec["dim"], spec["injected"])
        beacon = BeaconData("synthetic", pos, ranges)
    opts = MapOptions.create(
        model=BoundedError(E), outlier_fraction=spec["fraction"], min_size=spec["min_size"]
    )
    # Warm-up on 30 ranges: imports and the plugin registry load on the first search.
    warm_pos, warm_ranges, _ = synthetic(30, beacon.dim, 0.0)
    warm_opts = MapOptions.create(model=BoundedError(E), outlier_fraction=0.1, min_size=1.0)
    search_beacon(BeaconData("warm-up", warm_pos, warm_ranges), warm_opts)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    result = search_beacon(beacon, opts)
    wall = time.perf_counter() - t0
    s = result.search
    assert s is not None
    alive = s.leaf_kinds != LEAF_KINDS.index("dead_end")
    resolved = s.leaf_sizes[s.leaf_kinds == LEAF_KINDS.index("resolved")]
    return {
        "n": len(beacon),
        "q": result.outliers_tolerated,
        "wall": wall,
        "elapsed": result.elapsed,
        "boxes": result.stats["boxes_evaluated"],
        "tests": result.stats["tests"],
        "leaves": result.leaves,
        "area": float(s.leaf_sizes[alive].sum()),
        "leaf_area": float(np.median(resolved)) if resolved.size else None,
        "status": result.status,
        "stop": result.stop_reason,
        "truth_inside": None if truth is None else s.contains(truth),
        "rss_before_kib": before,
    }


# --------------------------------------------------------------------------- parent


def loads() -> str:
    return "/".join(f"{v:.2f}" for v in os.getloadavg())


def measure(spec: dict[str, Any], timeout: float, memory_gb: float) -> dict[str, Any]:
    """One worker process; its report plus ``outcome``, ``rss_kib`` and ``load``."""
    limit = int(memory_gb * 2**30)

    def restrict() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    load = os.getloadavg()[0]
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec)],
            stdout=out,
            stderr=err,
            preexec_fn=restrict,
        )
        deadline = time.monotonic() + timeout
        timed_out = False
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() > deadline:
                proc.kill()
                pid, status, usage = os.wait4(proc.pid, 0)
                timed_out = True
                break
            time.sleep(0.02)
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    report: dict[str, Any] = {"rss_kib": usage.ru_maxrss, "load": (load, os.getloadavg()[0])}
    code = proc.returncode
    if timed_out:
        report["outcome"] = f"timeout > {timeout:g} s"
    elif code == 0:
        report.update(json.loads(stdout.strip().splitlines()[-1]))
        report["outcome"] = "ok"
    elif "MemoryError" in stderr or code == -signal.SIGKILL:
        report["outcome"] = f"out of memory (limit {memory_gb:g} GB)"
    else:
        tail = stderr.strip().splitlines()[-1:] or [f"exit {code}"]
        report["outcome"] = f"error: {tail[0]}"
        failures.append(f"{spec}: {tail[0]}")
    return report


Point = tuple[str, Any]  # (sweep name, x value)


def run_grid(
    grid: dict[str, list[tuple[Any, dict[str, Any]]]], repeat: int, timeout: float, memory: float
) -> dict[Point, list[dict[str, Any]]]:
    """Every point once per round, in order of size within a sweep.

    A point that times out or runs out of memory is not run again, nor is any
    larger point of its sweep.
    """
    results: dict[Point, list[dict[str, Any]]] = {}
    stopped: dict[str, int] = {}  # sweep -> index of its first point that failed
    for round_ in range(repeat):
        for sweep, points in grid.items():
            for k, (x, spec) in enumerate(points):
                if k >= stopped.get(sweep, len(points)):
                    break
                report = measure(spec, timeout, memory)
                results.setdefault((sweep, x), []).append(report)
                if report["outcome"] != "ok":
                    stopped[sweep] = k
        print(f"  round {round_ + 1}/{repeat} done, load {loads()}", file=sys.stderr, flush=True)
    return results


def summary(reports: list[dict[str, Any]]) -> dict[str, Any] | None:
    ok = [r for r in reports if r["outcome"] == "ok"]
    if not ok:
        return None
    loads_ = [v for r in reports for v in r["load"]]
    return {
        "wall": statistics.median(r["wall"] for r in ok),
        "wall_min": min(r["wall"] for r in ok),
        "elapsed": statistics.median(r["elapsed"] for r in ok),
        "rss": max(r["rss_kib"] for r in ok) / 1024,
        "rss_before": max(r["rss_before_kib"] for r in ok) / 1024,
        "runs": len(ok),
        "load": f"{min(loads_):.2f}-{max(loads_):.2f}",
        **{
            k: ok[-1][k]
            for k in ("n", "q", "boxes", "tests", "leaves", "area", "leaf_area", "status")
        },
        "truth_inside": ok[-1]["truth_inside"],
    }


def fit(xs: Sequence[float], ys: Sequence[float]) -> float | None:
    """Slope of log y against log x by least squares (None with fewer than 2 points)."""
    if len(xs) < 2:
        return None
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def exponent(
    xs: Sequence[float], ys: Sequence[float], name: str, fmt: str
) -> tuple[float | None, str]:
    """Log-log slopes over all points and over the last three: the larger, and both as text."""
    whole = fit(xs, ys)
    if whole is None:
        return None, "- (fewer than two points)"
    text = f"{whole:.3f} over {name} = {fmt.format(xs[0])}..{fmt.format(xs[-1])}"
    slopes = [whole]
    if len(xs) > 3:
        tail = fit(xs[-3:], ys[-3:])
        assert tail is not None
        slopes.append(tail)
        text += f"; {tail:.3f} over the last three ({fmt.format(xs[-3])}..)"
    return max(slopes), text


def table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print()


HEAD = [
    "wall s (median [min])",
    "search s",
    "boxes",
    "tests",
    "leaves",
    "union",
    "peak RSS MB (before search)",
    "runs",
    "load 1 min",
]


def cells(s: dict[str, Any] | None, reports: list[dict[str, Any]]) -> list[str]:
    if s is None:
        outcome = next((r["outcome"] for r in reports if r["outcome"] != "ok"), "not run")
        rss = max((r["rss_kib"] for r in reports), default=0) / 1024
        load = "-" if not reports else f"{reports[0]['load'][0]:.2f}-{reports[0]['load'][1]:.2f}"
        return [f"**{outcome}**", "-", "-", "-", "-", "-", f"{rss:.0f}", "0", load]
    bad = [r["outcome"] for r in reports if r["outcome"] != "ok"]
    runs = f"{s['runs']}" + (f" (+{len(bad)} {bad[0]})" if bad else "")
    return [
        f"{s['wall']:.3f} [{s['wall_min']:.3f}]",
        f"{s['elapsed']:.3f}",
        f"{s['boxes']}",
        f"{s['tests']}",
        f"{s['leaves']}",
        f"{s['area']:.3g}",
        f"{s['rss']:.0f} ({s['rss_before']:.0f})",
        runs,
        s["load"],
    ]


def check_truth(label: str, s: dict[str, Any] | None) -> str:
    if s is None or s["truth_inside"] is None:
        return "-"
    if not s["truth_inside"]:
        failures.append(f"{label}: true position outside the surviving leaves")
    return "yes" if s["truth_inside"] else "**no**"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="reduced grid, one round")
    parser.add_argument("--repeat", type=int, default=None, help="rounds (default 3; quick 1)")
    parser.add_argument("--timeout", type=float, default=150.0, help="seconds per measurement")
    parser.add_argument("--memory-limit", type=float, default=4.0, help="GB per worker")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(worker(json.loads(args.worker))))
        return 0
    repeat = args.repeat or (1 if args.quick else 3)
    timeout = min(args.timeout, 20.0) if args.quick else args.timeout

    ns = [10**2, 10**3, 10**4] if args.quick else [10**2, 10**3, 10**4, 10**5, 10**6]
    sizes = [1e-1, 1e-2, 1e-3] if args.quick else [1e-1, 1e-2, 1e-3, 1e-4]
    fractions = [0.0, 0.1] if args.quick else [0.0, 0.05, 0.1, 0.2]
    dims = [(2, 10**3), (3, 10**3)]
    if not args.quick:
        dims += [(2, 10**4), (3, 10**4)]

    def synth(n: int, dim: int = 2, fraction: float = 0.1, min_size: float = 0.01):
        return {
            "data": "synthetic",
            "n": n,
            "dim": dim,
            "injected": fraction / 2,
            "fraction": fraction,
            "min_size": min_size,
        }

    grid: dict[str, list[tuple[Any, dict[str, Any]]]] = {
        "N": [(n, synth(n)) for n in ns],
        "min size": [
            (m, {"data": "plaza1", "beacon": "0", "fraction": 0.1, "min_size": m}) for m in sizes
        ],
        "outliers": [(f, synth(1000, fraction=f)) for f in fractions],
    }
    for d in sorted({d for d, _ in dims}):  # one sweep per dimension, in order of N
        grid[f"dim {d}"] = [
            ((d, n), synth(n, d, min_size=MIN_SIZE_0_1M[d])) for dd, n in dims if dd == d
        ]
    print(
        f"sosbox scaling: E = {E:g} m, one search_beacon per fresh process, {repeat} "
        f"interleaved round(s), timeout {timeout:g} s, RLIMIT_AS {args.memory_limit:g} GB "
        f"per worker; peak RSS = ru_maxrss of the worker from os.wait4; load {loads()}\n"
    )
    wall0 = time.perf_counter()
    results = run_grid(grid, repeat, timeout, args.memory_limit)

    def got(sweep: str, x: Any) -> tuple[dict[str, Any] | None, list[dict[str, Any]]]:
        reports = results.get((sweep, x), [])
        return summary(reports), reports

    # 1. N
    print(
        "**1. N ranges: synthetic 2D beacon, noise within ±4 m, 5 % outliers injected, "
        "10 % tolerated, min size 0.01 m²**\n"
    )
    rows, xs, ts = [], [], []
    for n in ns:
        s, reports = got("N", n)
        per = "-" if s is None else f"{s['elapsed'] / max(s['tests'], 1) * 1e6:.2f}"
        rows.append([f"{n:.0e}", *cells(s, reports), per, check_truth(f"N = {n}", s)])
        if s is not None:
            xs.append(n)
            ts.append(s["wall"])
    table(["N", *HEAD, "search us/test", "truth in union"], rows)
    a, a_text = exponent(xs, ts, "N", "{:.0e}")
    print(f"fitted: wall time ~ N^a, a = {a_text}\n")
    verdicts.append(
        ("time grows no faster than N^1.1 (larger fit)", a is not None and a <= 1.1, a_text)
    )

    # 2. min size
    print("**2. min size: Plaza1 beacon 0 (902 ranges), outliers 0.1 (q = 90), E = 4 m**\n")
    rows, xs, leaf, bs, ts = [], [], [], [], []
    for m in sizes:
        s, reports = got("min size", m)
        area = "-" if s is None or s["leaf_area"] is None else f"{s['leaf_area']:.3g}"
        rows.append([f"{m:g}", area, *cells(s, reports)])
        if s is not None and s["leaf_area"] is not None:
            xs.append(1 / m)
            leaf.append(1 / s["leaf_area"])
            bs.append(s["boxes"])
            ts.append(s["wall"])
    table(["min size m²", "leaf area m² (median resolved)", *HEAD], rows)
    b, b_text = exponent(leaf, bs, "1/leaf area", "{:.3g}")
    _, b_min_text = exponent(xs, bs, "1/min_size", "{:g}")
    _, c_text = exponent(leaf, ts, "1/leaf area", "{:.3g}")
    print(f"fitted: boxes evaluated ~ (1/leaf area)^b, b = {b_text}")
    print(f"        boxes evaluated ~ (1/min_size)^b', b' = {b_min_text}")
    print(f"        wall time ~ (1/leaf area)^c, c = {c_text}")
    print(
        "(the quad split halves both sides, so the leaves' area falls in steps of 4, not\n"
        "with min_size: b, against the leaves' own area, is the exponent of the target)\n"
    )
    verdicts.append(
        (
            "boxes grow no faster than (1/leaf area)^0.6 (larger fit)",
            b is not None and b <= 0.6,
            b_text,
        )
    )
    # 3. outliers
    print(
        "**3. outlier fraction: synthetic 2D beacon, 10³ ranges, half the tolerated "
        "fraction injected, min size 0.01 m²**\n"
    )
    rows = []
    for f in fractions:
        s, reports = got("outliers", f)
        q = "-" if s is None else f"{s['q']}"
        rows.append([f"{f:g}", q, *cells(s, reports), check_truth(f"outliers {f}", s)])
    table(["tolerated", "q", *HEAD, "truth in union"], rows)

    # 4. dimension
    print(
        "**4. dimension: synthetic beacon, 5 % outliers injected, 10 % tolerated, "
        "leaves down to 0.1 m wide**\n"
    )
    rows = []
    for d, n in dims:
        s, reports = got(f"dim {d}", (d, n))
        rows.append(
            [
                f"{d}D",
                f"{n:.0e}",
                f"{MIN_SIZE_0_1M[d]:g}",
                *cells(s, reports),
                check_truth(f"{d}D", s),
            ]
        )
    table(["dim", "N", "min size", *HEAD, "truth in union"], rows)

    # memory targets
    gb = 1024.0
    for label, sweep, x in (
        ("Plaza1 beacon 0 at min size 1e-4", "min size", 1e-4),
        ("one beacon with 10^6 ranges", "N", 10**6),
    ):
        if x not in (sizes if sweep == "min size" else ns):
            print(f"(peak RSS target for {label}: not in this grid)\n")
            continue
        s, reports = got(sweep, x)
        if s is None:
            outcome = reports[0]["outcome"] if reports else "not run"
            verdicts.append((f"peak RSS <= 1 GB, {label}", False, outcome))
        else:
            verdicts.append(
                (f"peak RSS <= 1 GB, {label}", s["rss"] <= gb, f"{s['rss']:.0f} MB peak RSS")
            )
    print("**Targets**\n")
    for name, met, numbers in verdicts:
        print(f"- {'MET' if met else 'NOT MET'}: {name}: {numbers}")
    print(f"\ntotal wall {time.perf_counter() - wall0:.0f} s, load {loads()}")
    if failures:
        print("\nFAILURES: " + "; ".join(failures))
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
