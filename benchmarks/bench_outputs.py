"""Cost of ``sosbox map``'s outputs and of ``--trajectory`` interpolation on Plaza1.

    python benchmarks/bench_outputs.py [--runs N]

Plaza1 is mapped once (outliers 0.1, error bound 4 m, min size 0.01 m^2, the
searches kept).  Then, each the median of ``N`` runs (default 20) in this
process:

1. every ``--format`` rendered from the result (the JSON document built
   included), with and without ``--leaves``, and its size in bytes;
2. one streamed JSON Lines line: append, flush and fsync (``JsonlStream``);
3. loading the ranges with their recorded robot positions, and loading them
   without (``t,beacon_id,range``) with the positions interpolated from the
   trajectory (9658 poses).

Compare the costs with the search time printed first.  The load average is
printed too: the figures mean little on a busy machine.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sosbox_range.io.measurements import load_measurements, load_truth, plaza1
from sosbox_range.mapping.batch import map_beacons
from sosbox_range.output.document import to_dict
from sosbox_range.output.formats import FORMATS, render
from sosbox_range.output.jsonl_stream import JsonlStream


def median_time(fn: Callable[[], Any], runs: int) -> float:
    """Median wall time of ``fn()`` over ``runs`` calls, in seconds."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    runs = parser.parse_args().runs
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    data = plaza1()
    measurements = load_measurements(data.ranges)
    result = map_beacons(
        measurements,
        truth=load_truth(data.beacons),
        outlier_fraction=0.1,
        error_bound=4.0,
        min_size=0.01,
        keep_search=True,
    )
    print(f"Plaza1 search: {result.total:.3f} s for {len(result.beacons)} beacons")
    print(f"\n{'format':<18}{'median [ms]':>12}{'bytes':>12}")
    for fmt in FORMATS:
        for leaves in (False, True) if fmt in ("json", "jsonl") else (False,):
            size = len(render(to_dict(result, {}, leaves), fmt))
            ms = 1e3 * median_time(
                lambda f=fmt, lv=leaves: render(to_dict(result, {}, lv), f), runs
            )
            label = fmt + (" --leaves" if leaves else "")
            print(f"{label:<18}{ms:>12.2f}{size:>12}")
    with tempfile.TemporaryDirectory() as tmp:
        stream = JsonlStream(Path(tmp) / "s.jsonl")
        beacon = to_dict(result)["beacons"][0]
        ms = 1e3 * median_time(lambda: stream.write(beacon), runs)
        stream.close()
        print(f"\nstreamed line (append, flush, fsync): {ms:.2f} ms per beacon")
        bare = Path(tmp) / "bare.csv"
        with data.ranges.open(newline="") as src, bare.open("w", newline="") as dst:
            w = csv.writer(dst)
            w.writerow(["t", "beacon_id", "range"])
            w.writerows([r["t"], r["beacon_id"], r["range"]] for r in csv.DictReader(src))
        recorded = 1e3 * median_time(lambda: load_measurements(data.ranges), runs)
        interpolated = 1e3 * median_time(
            lambda: load_measurements(bare, trajectory=data.trajectory), runs
        )
    print(f"load ranges with positions:          {recorded:.1f} ms")
    print(f"load t,beacon_id,range + trajectory: {interpolated:.1f} ms")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
