"""Map Plaza1 (4 beacons, 3529 ranges) with every backend and print the wall times.

    python benchmarks/bench_plaza1.py [--budget SECONDS] [--every K]

Settings: --outliers 0.1 --error-bound 4 --min-size 0.01 (the README's main job).

1. The default backend (``auto``: closed form for these separable families) maps
   the full data set, in process (``map_beacons``) and as the whole ``sosbox
   map`` command (subprocess, start-up, JSON and figure included).
2. The SDP backends (clarabel, scs, cvxpy, and the reference paper's
   architecture: cvxpy with ``rebuild = true``, one modelling-layer problem per
   test) are far slower per test, so they map a subsample (every K-th range of
   every beacon) under a time budget per beacon.  Their time per solve is
   measured there and extrapolated to the number of solves the full run needs
   (counted by the auto run); the table says which numbers are measured and
   which are extrapolated.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sosbox_range import BeaconData, MapOptions, Measurements, load_measurements, map_beacons
from sosbox_range.io.measurements import plaza1

SETTINGS = {"outlier_fraction": 0.1, "min_size": 0.01}
ERROR_BOUND = 4.0
SDP_BACKENDS = [
    ("clarabel", "clarabel", {}),
    ("scs", "scs", {}),
    ("cvxpy", "cvxpy", {}),
    ("cvxpy rebuild (paper)", "cvxpy", {"rebuild": True}),
]


def subsample(data: Measurements, every: int) -> Measurements:
    return Measurements(
        data.source,
        data.dim,
        tuple(BeaconData(b.id, b.positions[::every], b.ranges[::every]) for b in data.beacons),
    )


def run(data: Measurements, backend: str, options: dict[str, object], budget: float | None):
    opts = MapOptions.create(
        error_bound=ERROR_BOUND,
        backend=backend,
        backend_options=options,
        time_budget=budget,
        **SETTINGS,
    )
    t0 = time.perf_counter()
    result = map_beacons(data, opts)
    wall = time.perf_counter() - t0
    solves = sum(b.stats["solves"] for b in result.beacons)
    stops = sorted({b.stop_reason for b in result.beacons})
    return wall, result, solves, stops


def cli_wall() -> float:
    d = plaza1()
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            sys.executable,
            "-m",
            "sosbox.cli.main",
            "map",
            str(d.ranges),
            "--truth",
            str(d.beacons),
            "--trajectory",
            str(d.trajectory),
            "--model",
            "range",
            "--outliers",
            "0.1",
            "--error-bound",
            "4",
            "--min-size",
            "0.01",
            "-o",
            str(Path(tmp) / "p.json"),
            "--plot",
            str(Path(tmp) / "p.png"),
            "--quiet",
        ]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=float, default=20.0, help="SDP seconds per beacon")
    parser.add_argument("--every", type=int, default=20, help="subsample: every K-th range")
    parser.add_argument("--repeat", type=int, default=3, help="repeats of the default run")
    args = parser.parse_args()

    data = load_measurements(plaza1().ranges)
    print(
        f"Plaza1: {len(data.beacons)} beacons, {data.n_measurements} ranges; "
        f"outliers 0.1, error bound 4 m, min size 0.01 m^2"
    )
    map_beacons(subsample(data, 50), MapOptions.create(error_bound=ERROR_BOUND))  # warm-up
    runs = [run(data, "auto", {}, None) for _ in range(args.repeat)]
    walls = sorted(r[0] for r in runs)
    searches = sorted(r[1].total for r in runs)
    full_solves = runs[0][2]
    wall, search = statistics.median(walls), statistics.median(searches)
    clis = sorted(cli_wall() for _ in range(args.repeat))
    print()
    print(
        f"default backend (auto), full data, measured (median of {args.repeat}, min in brackets):"
    )
    print(
        f"  map_beacons wall      {wall:8.3f} s  [{walls[0]:.3f}]  (search {search:.3f} s "
        f"[{searches[0]:.3f}], {full_solves} solves, "
        f"{search / full_solves * 1e6:.2f} us per solve)"
    )
    print(
        f"  sosbox map command    {statistics.median(clis):8.3f} s  [{clis[0]:.3f}]  "
        "(new process: start-up, load, search, JSON, figure)"
    )
    sub = subsample(data, args.every)
    _, sub_auto, sub_solves, _ = run(sub, "auto", {}, None)
    print()
    print(
        f"subsample: every {args.every}th range ({sub.n_measurements} ranges), "
        f"time budget {args.budget:g} s per beacon:"
    )
    head = (
        f"  {'backend':<24}{'measured s':>11}{'stop':>13}{'solves':>9}{'us/solve':>10}"
        f"{'full run s (extrap.)':>22}{'x auto':>10}"
    )
    print(head)
    print(
        f"  {'auto':<24}{sub_auto.total:>11.3f}{'exhausted':>13}{sub_solves:>9}"
        f"{sub_auto.total / max(sub_solves, 1) * 1e6:>10.2f}{search:>22.3f}{1.0:>10.1f}"
    )
    for label, backend, options in SDP_BACKENDS:
        _, res, solves, stops = run(sub, backend, options, args.budget)
        per = res.total / max(solves, 1)
        extrap = per * full_solves
        print(
            f"  {label:<24}{res.total:>11.3f}{','.join(stops):>13}{solves:>9}{per * 1e6:>10.1f}"
            f"{extrap:>22.1f}{extrap / search:>10.0f}"
        )
    print()
    print("measured: the auto rows and every 'measured s' column; 'full run s' for the SDP")
    print("backends = (measured seconds per solve on the subsample) x (solves of the full")
    print("auto run), i.e. an extrapolation per test, not a measurement.")


if __name__ == "__main__":
    main()
