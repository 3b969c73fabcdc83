"""The outlier bracket, the point-count budget and the final tightening on bundled Plaza1.

    python benchmarks/bench_budget_tighten.py [--min-size 0.01] [--error-bound 1]

Scale model, ``--outliers auto``.  Per beacon: the bracket ``[c_lo, c_hi]``, the
surveyed beacon's own count (at its true position, best ``s``), and side by
side the old rule (``c_lo + ceil(4 sqrt(c_lo + 1))``, no tightening) and the
new one (``c_hi + ceil(1 sqrt(c_hi + 1))``, then the tightening): tolerated,
box size before / after tightening [m^2], truth inside, CPU seconds.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from sosbox_range import MapOptions, load_measurements, load_truth
from sosbox_range.io.measurements import plaza1
from sosbox_range.mapping.budget import auto_tolerated, fraction_for, search_tuned
from sosbox_range.mapping.passes import search_pass, with_model_resolution
from sosbox_range.mapping.point_count import counts_at
from sosbox_range.models.range_models import ScaledRange


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--min-size", type=float, default=0.01)
    parser.add_argument("--error-bound", type=float, default=1.0)
    args = parser.parse_args()
    d = plaza1()
    data, truth = load_measurements(d.ranges), load_truth(d.beacons)
    model = ScaledRange(args.error_bound)
    print(f"Plaza1, scale model, --error-bound {args.error_bound:g}, --min-size {args.min_size:g}")
    print()
    print(
        "| beacon | c_lo | c_hi | truth's count | old: tolerated / size / inside / CPU s "
        "| new: tolerated / before -> after / inside / CPU s |"
    )
    print("|---|---:|---:|---:|---|---|")
    for beacon in data.beacons:
        opts = MapOptions.create(model=model, auto_outliers=1.0, min_size=args.min_size)
        settings = with_model_resolution(opts.settings, model, beacon.dim)
        started = time.process_time()
        new = search_tuned(beacon, opts, settings, truth[beacon.id])
        new_cpu = time.process_time() - started
        budget = new.budget or {}
        c_lo = budget["c_lo"]
        started = time.process_time()
        old_tolerated = auto_tolerated(c_lo, 4.0)
        fraction = fraction_for(old_tolerated, len(beacon))
        old = search_pass(
            beacon, opts, replace(settings, outlier_fraction=fraction), truth[beacon.id]
        )
        old_cpu = time.process_time() - started  # the final pass only: its first pass is shared
        point = np.asarray([truth[beacon.id]])
        own = int(counts_at(point, beacon.positions, beacon.ranges, model).counts[0])
        tight = new.tightening or {}
        print(
            f"| {beacon.id} | {c_lo} | {budget['c_hi']} | {own} "
            f"| {old_tolerated} / {old.size:.2f} / {old.contains_truth} / +{old_cpu:.1f} "
            f"| {new.outliers_tolerated} / {tight.get('before', float('nan')):.2f} -> "
            f"{new.size:.2f} / {new.contains_truth} / {new_cpu:.1f} |",
            flush=True,
        )
    print()
    print("old CPU: its final pass only (+); new CPU: the whole beacon (first pass included).")


if __name__ == "__main__":
    main()
