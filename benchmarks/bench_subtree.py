"""One Plaza1 beacon searched serially and split into subtrees on worker processes.

    python benchmarks/bench_subtree.py [--min-size 1e-3 1e-4 1e-5] [--pieces 2] [--workers 2]
                                       [--beacon 0] [--no-inner-boxes]

The search is the one ``sosbox map`` runs for the beacon (bounded error 4 m,
10 % outliers tolerated, the model's default box, recentred parameters), at
each ``--min-size``.  For each it prints:

* serial: one ``sosbox.search`` in a worker process of its own;
* split: ``split_search`` (first levels) and ``finish_split`` (merge,
  tightening) in this process, the ``--pieces`` pieces on a pool of
  ``--workers`` processes (``search_piece``).

Columns: wall time [s] (the whole split search, pieces' transfer included);
CPU time [s] (this process plus the workers, each measured with
``time.process_time`` around its own work); the split's wall time by phase
(first levels, pieces on the pool, merge and tightening); whether the merged result equals
the serial one (leaves, kinds, outlier counts, clusters, counters: yes / no);
the peak RSS [MB] of every process involved (``ru_maxrss``: interpreter,
imports and warm-up included; a worker that ran two pieces is listed once per
piece); the pickled size of the largest piece [kB]; and the 1-minute load
average before and after the row (``os.getloadavg()``), as other work on the
machine changes the times.  Worker processes are spawned and warmed up
(imports and a small search) before anything is timed.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import pickle
import resource
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

import sosbox.api as api
from sosbox import SearchResult, Settings
from sosbox.engine.subtree import SubtreePiece
from sosbox.plugin_api import recentre
from sosbox_range import MapOptions, load_measurements
from sosbox_range.io.measurements import plaza1
from sosbox_range.mapping.passes import with_model_resolution

ERROR_BOUND = 4.0
OUTLIERS = 0.1


@dataclass(frozen=True)
class Job:
    """The inputs of one beacon search, as ``search_beacon`` builds them."""

    family: str
    theta: np.ndarray
    box: tuple[list[float], list[float]]
    settings: Settings


@dataclass(frozen=True)
class Timed:
    """What a worker did: its result, CPU and wall time, its peak RSS [MB] and pid."""

    result: SearchResult
    cpu: float
    wall: float
    peak_mb: float
    pid: int


@cache
def job(beacon: int, min_size: float, inner_boxes: bool) -> Job:
    data = load_measurements(plaza1().ranges).beacons[beacon]
    opts = MapOptions.create(
        error_bound=ERROR_BOUND,
        outlier_fraction=OUTLIERS,
        min_size=min_size,
        inner_boxes=inner_boxes,
    )
    model, dim = opts.model, data.dim
    settings = with_model_resolution(opts.settings, model, dim)
    lo, hi = model.default_box(data.positions, data.ranges, settings.budget(len(data)))
    theta = model.parameters(data.positions, data.ranges)
    local = recentre(theta, model.axes(dim, theta.shape[1]), lo[:dim], hi[:dim])
    box_lo, box_hi = model.with_unknowns(local.lo, local.hi)
    box = (list(map(float, box_lo)), list(map(float, box_hi)))
    return Job(model.family(dim), local.parameters, box, settings)


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def warm_up(pause: float) -> int:
    """Load the lazily imported modules with a small search; hold the worker a moment."""
    w = job(0, 1.0, True)
    api.search(w.family, w.theta, w.box, settings=w.settings)
    time.sleep(pause)
    return os.getpid()


def run_serial(beacon: int, min_size: float, inner_boxes: bool) -> Timed:
    w = job(beacon, min_size, inner_boxes)
    cpu, wall = time.process_time(), time.perf_counter()
    result = api.search(w.family, w.theta, w.box, settings=w.settings)
    return Timed(
        result, time.process_time() - cpu, time.perf_counter() - wall, peak_mb(), os.getpid()
    )


def run_piece(piece: SubtreePiece, beacon: int, min_size: float, inner_boxes: bool) -> Timed:
    w = job(beacon, min_size, inner_boxes)
    cpu, wall = time.process_time(), time.perf_counter()
    result = api.search_piece(piece, w.family, w.theta, settings=w.settings)
    return Timed(
        result, time.process_time() - cpu, time.perf_counter() - wall, peak_mb(), os.getpid()
    )


def warm_pool(workers: int) -> ProcessPoolExecutor:
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    # One warm-up per worker: each holds its worker long enough for the next to start.
    pids = set(pool.map(warm_up, [1.0] * workers))
    assert len(pids) == workers, f"warm-up reached {len(pids)} of {workers} workers"
    return pool


def same(a: SearchResult, b: SearchResult) -> bool:
    return bool(
        np.array_equal(a.leaves_lo, b.leaves_lo)
        and np.array_equal(a.leaves_hi, b.leaves_hi)
        and np.array_equal(a.leaf_kinds, b.leaf_kinds)
        and np.array_equal(a.leaf_outliers, b.leaf_outliers)
        and a.clusters == b.clusters
        and a.stats == b.stats
        and a.stop_reason == b.stop_reason
    )


@dataclass(frozen=True)
class SplitRun:
    """The split search: its result, wall and CPU times, the pieces' reports."""

    result: SearchResult
    wall: float
    cpu: float
    phases: tuple[float, float, float]  # wall of the first levels, the pieces, the merge
    reports: list[Timed]
    largest: int  # pickled size of the largest piece [bytes]


def split_run(
    pool: Executor, beacon: int, min_size: float, inner_boxes: bool, pieces: int
) -> SplitRun:
    w = job(beacon, min_size, inner_boxes)
    cpu, start = time.process_time(), time.perf_counter()
    done = api.split_search(w.family, w.theta, w.box, pieces, settings=w.settings)
    split = time.perf_counter()
    futures = [pool.submit(run_piece, p, beacon, min_size, inner_boxes) for p in done.pieces]
    reports = [f.result() for f in futures]
    searched = time.perf_counter()
    merged = api.finish_split(
        done, [r.result for r in reports], w.family, w.theta, settings=w.settings
    )
    end = time.perf_counter()
    cpu = time.process_time() - cpu + sum(r.cpu for r in reports)
    largest = max((len(pickle.dumps(p)) for p in done.pieces), default=0)
    phases = (split - start, searched - split, end - searched)
    return SplitRun(merged, end - start, cpu, phases, reports, largest)


def row(cells: list[Any]) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--min-size", type=float, nargs="+", default=[1e-3, 1e-4, 1e-5])
    parser.add_argument("--pieces", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--beacon", type=int, default=0, help="index of the Plaza1 beacon")
    parser.add_argument("--no-inner-boxes", dest="inner_boxes", action="store_false")
    args = parser.parse_args()
    w = job(args.beacon, args.min_size[0], args.inner_boxes)
    print(
        f"Plaza1 beacon {args.beacon} ({w.theta.shape[0]} ranges), {w.family}, "
        f"outliers {OUTLIERS:g}, inner boxes {args.inner_boxes}; split: {args.pieces} pieces "
        f"on {args.workers} worker processes; {os.cpu_count()} cores"
    )
    print()
    header = [
        "min size",
        "run",
        "wall [s]",
        "CPU [s]",
        "first levels + pieces + merge [s]",
        "leaves",
        "equal",
        "peak RSS [MB]",
        "largest piece [kB]",
        "load before / after",
    ]
    print(row(header))
    print(row(["---:", "---", "---:", "---:", "---", "---:", "---", "---", "---:", "---"]))
    with warm_pool(1) as solo, warm_pool(args.workers) as pool:
        for min_size in args.min_size:
            size = f"{min_size:g}"
            load = os.getloadavg()[0]
            s = solo.submit(run_serial, args.beacon, min_size, args.inner_boxes).result()
            after = os.getloadavg()[0]
            loads = f"{load:.2f} / {after:.2f}"
            serial_cells = [size, "serial", f"{s.wall:.2f}", f"{s.cpu:.2f}", s.result.n_leaves]
            cells = [*serial_cells[:4], "", serial_cells[4], "", f"{s.peak_mb:.0f}", "", loads]
            print(row(cells), flush=True)
            run = split_run(pool, args.beacon, min_size, args.inner_boxes, args.pieces)
            load, after = after, os.getloadavg()[0]
            loads = f"{load:.2f} / {after:.2f}"
            peaks = ", ".join(
                [f"main {peak_mb():.0f}"] + [f"worker {r.pid} {r.peak_mb:.0f}" for r in run.reports]
            )
            equal = "yes" if same(run.result, s.result) else "no"
            phases = " + ".join(f"{t:.2f}" for t in run.phases)
            split_cells = [size, f"split {args.pieces}", f"{run.wall:.2f}", f"{run.cpu:.2f}"]
            piece_kb = f"{run.largest / 1024:.1f}"
            cells = [*split_cells, phases, run.result.n_leaves, equal, peaks, piece_kb, loads]
            print(row(cells), flush=True)


if __name__ == "__main__":
    main()
