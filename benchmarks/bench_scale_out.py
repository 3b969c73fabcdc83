"""Scale-out of ``map_beacons``: jobs 1, jobs 2 and a 2-worker Dask LocalCluster, in one run.

    python benchmarks/bench_scale_out.py [--beacons 200] [--min-size 1e-6] [--no-dask]

Maps Plaza1 (4 beacons; jobs 1 and 2) and the seeded synthetic set of
``benchmarks/synthetic_beacons.py`` (jobs 1, jobs 2, Dask) and prints per run
the wall time of the mapping, the wall time with the pool's or cluster's
start and stop, the CPU time of every process involved (this one, the fork
server and its task processes, the Dask nannies and workers), whether the
JSON equals jobs 1's apart from timings (the ``timing`` table and each
beacon's ``elapsed`` removed), and the parallel efficiency
``wall(jobs 1) / (2 wall)``.  The load average is printed beside: the
efficiency means little on a busy machine.  Last, the pickled size of what a
worker sends back per beacon (the :func:`~sosbox_range.mapping.results.summary`)
against the full result with ``keep_search=True``.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import pickle
import resource
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sosbox_range import load_measurements, load_truth, map_beacons
from sosbox_range.io.measurements import Measurements, plaza1
from sosbox_range.mapping.results import MappingResult, summary
from sosbox_range.output.document import to_dict
from sosbox_range.parallel.executors import open_executor

sys.path.insert(0, str(Path(__file__).resolve().parent))
import synthetic_beacons


@dataclass(frozen=True)
class Run:
    """One mapping: its result, the mapping's wall time, the run's wall and CPU time."""

    label: str
    result: MappingResult
    map_wall: float
    wall: float
    cpu: float


def _cpu() -> float:
    """CPU seconds of this process and of its reaped children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _stop_forkserver() -> None:
    """Stop the fork server and reap it, so that its CPU time (and its tasks') is counted."""
    from multiprocessing import forkserver

    stop = getattr(forkserver._forkserver, "_stop", None)  # CPython's own test hook
    if stop is not None:
        stop()


@contextlib.contextmanager
def _measured() -> Iterator[dict[str, float]]:
    out: dict[str, float] = {}
    wall, cpu = time.perf_counter(), _cpu()
    yield out
    out["wall"], out["cpu"] = time.perf_counter() - wall, _cpu() - cpu


def _run(label: str, mapper: Callable[[], MappingResult], after: Callable[[], None]) -> Run:
    with _measured() as m:
        started = time.perf_counter()
        result = mapper()
        map_wall = time.perf_counter() - started
        after()
    return Run(label, result, map_wall, m["wall"], m["cpu"])


def without_timing(result: MappingResult) -> dict[str, Any]:
    """The JSON dict without the ``timing`` table and the beacons' ``elapsed``."""
    out = to_dict(result)
    out.pop("timing")
    for b in out["beacons"]:
        b.pop("elapsed")
    return out


def runs(
    data: Measurements, truth: dict[str, tuple[float, ...]], dask: bool, **options: Any
) -> list[Run]:
    """jobs 1, jobs 2 (the built-in pool) and, with ``dask``, a 2-worker LocalCluster."""
    out = [
        _run("jobs 1", lambda: map_beacons(data, truth=truth, **options), lambda: None),
        _run("jobs 2", lambda: map_beacons(data, truth=truth, jobs=2, **options), _stop_forkserver),
    ]
    if dask:
        with _measured() as m, open_executor("dask", workers=2) as pool:
            started = time.perf_counter()
            result = map_beacons(data, truth=truth, executor=pool, **options)
            map_wall = time.perf_counter() - started
        out.append(Run("dask 2 workers", result, map_wall, m["wall"], m["cpu"]))
    return out


def report(title: str, results: list[Run]) -> None:
    """One table: wall, CPU, identical JSON and parallel efficiency against jobs 1."""
    serial = results[0]
    reference = without_timing(serial.result)
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print(f"\n{title} (load average {load}; {os.cpu_count()} cores)")
    print("| run | map wall [s] | wall with start/stop [s] | CPU [s] | JSON = jobs 1 |", end="")
    print(" efficiency |")
    print("|---|---|---|---|---|---|")
    for r in results:
        same = "yes" if without_timing(r.result) == reference else "NO"
        eff = "-" if r is serial else f"{serial.map_wall / (2 * r.map_wall):.0%}"
        print(f"| {r.label} | {r.map_wall:.2f} | {r.wall:.2f} | {r.cpu:.2f} | {same} | {eff} |")


def payload(label: str, result: MappingResult) -> None:
    """Pickled bytes per beacon: the summary a worker sends against the full result."""
    small = [len(pickle.dumps(summary(b))) for b in result.beacons]
    full = [len(pickle.dumps(b)) for b in result.beacons]
    print(
        f"{label}: payload per beacon: summary {sum(small) / len(small) / 1e3:.1f} kB (max "
        f"{max(small) / 1e3:.1f}), full result {sum(full) / len(full) / 1e3:.1f} kB (max "
        f"{max(full) / 1e3:.1f}): {sum(small) / sum(full):.1%} of it"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beacons", type=int, default=200, help="synthetic beacons")
    parser.add_argument("--min-size", type=float, default=1e-6, help="synthetic set's min_size")
    parser.add_argument("--no-dask", action="store_true", help="skip the Dask run")
    args = parser.parse_args()
    print(f"start method of the built-in pool: {multiprocessing.get_all_start_methods()}")

    d = plaza1()
    p_data, p_truth = load_measurements(d.ranges), load_truth(d.beacons)
    plaza = runs(p_data, p_truth, False, outlier_fraction=0.1, error_bound=4.0)
    report("Plaza1, 4 beacons, --outliers 0.1 --error-bound 4", plaza)

    syn = synthetic_beacons.generate(args.beacons)
    options = {
        "outlier_fraction": synthetic_beacons.OUTLIER_FRACTION,
        "error_bound": synthetic_beacons.ERROR,
        "min_size": args.min_size,
    }
    results = runs(syn.measurements, syn.truth, not args.no_dask, **options)
    report(
        f"synthetic: {args.beacons} beacons, {syn.n_ranges} ranges ({syn.n_outliers} outliers), "
        f"min_size {args.min_size:g}",
        results,
    )
    print()
    payload("Plaza1", plaza[0].result)
    payload("synthetic", results[0].result)


if __name__ == "__main__":
    main()
