"""Cost of the map figure on Plaza1, and of recording the explored boxes for it.

    python benchmarks/bench_figure.py [--runs N]

Maps the four Plaza1 beacons with the demo settings (``--model scale
--error-bound 1 --outliers auto --min-size 0.01``) twice in this process: once
as ``sosbox map --plot`` does now (the search kept for the zooms' leaves, no
explored boxes recorded) and once as ``--plot --show-explored`` does (and as
every ``--plot`` did before: ``record_explored``).  Then each figure format is
rendered ``N`` times (default 5), without and with the explored boxes; the
table gives the median time (min in brackets) and the file size.  Timings
mean little on a busy machine: the load average is printed.
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import time

from sosbox.plugin_api import Settings
from sosbox_range.io.measurements import load_measurements, load_trajectory, load_truth, plaza1
from sosbox_range.mapping.batch import map_beacons
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.results import MappingResult
from sosbox_range.models.range_models import ScaledRange
from sosbox_range.output.plot import FORMATS, save_figure
from sosbox_range.output.plot_parts import explored_boxes


def _map(record_explored: bool) -> tuple[MappingResult, float]:
    data = plaza1()
    options = MapOptions(
        Settings(min_size=0.01, record_explored=record_explored),
        model=ScaledRange(1.0, (0.8, 1.2)),
        auto_outliers=4.0,
    )
    started = time.perf_counter()
    result = map_beacons(
        load_measurements(data.ranges), options, truth=load_truth(data.beacons), keep_search=True
    )
    return result, time.perf_counter() - started


def main() -> None:
    """Print the mapping times and the rendering table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="renders per format (default 5)")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    plain, t_plain = _map(False)
    explored, t_explored = _map(True)
    n_explored = sum(len(explored_boxes(b)[0]) for b in explored.beacons)
    print(f"mapping, --plot:                  {t_plain:6.2f} s")
    print(f"mapping, --plot --show-explored:  {t_explored:6.2f} s  ({n_explored} explored boxes)")
    data = plaza1()
    positions = load_measurements(data.ranges).robot_positions
    trajectory = load_trajectory(data.trajectory)
    print(f"\n{'format':<8}{'explored':<10}{'median s':>10}{'min s':>9}{'size kB':>10}")
    for fmt in FORMATS:
        for result, shown in ((plain, False), (explored, True)):
            times, size = [], 0
            for _ in range(args.runs):
                buf = io.BytesIO()
                started = time.perf_counter()
                save_figure(buf, result, positions, trajectory, fmt=fmt, show_explored=shown)
                times.append(time.perf_counter() - started)
                size = len(buf.getvalue())
            print(
                f"{fmt:<8}{'yes' if shown else 'no':<10}{statistics.median(times):>10.2f}"
                f"{min(times):>9.2f}{size / 1000:>10.0f}"
            )
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
