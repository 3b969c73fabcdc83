"""Clustering cost for tiny leaves in a huge initial box.

The engine clusters leaves with ``tol = 1e-9 * initial box width``; with a box
of width 2e5 that is 2e-4, far above leaves of width 1e-10, so every leaf of a
solution region lies within ``tol`` of its neighbours.  This script builds
``L`` such leaves in two grids far apart and times
:func:`sosbox.engine.clusters.connected_components` on them, each run in a
fresh subprocess so that its peak resident memory (``ru_maxrss``) and the
tracemalloc peak of the call are its own.  Two layouts: *packed* (a
contiguous paving of 1e-10 squares, as a search of a point-like solution
produces) and *spread* (the same squares 3e-5 apart: each is within ``tol`` of
dozens of others, but few share a cell of side ``tol / 2``).

Run ``python benchmarks/bench_clusters.py`` (about a minute) or pass leaf
counts: ``python benchmarks/bench_clusters.py 1000 10000``.  Memory should grow
about linearly with ``L``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

BOX_WIDTH = 2e5
LEAF_WIDTH = 1e-10
LAYOUTS = {"packed": LEAF_WIDTH, "spread": 3e-5}
DEFAULT_COUNTS = (1_000, 10_000, 100_000)

_CHILD = """
import json, resource, sys, time, tracemalloc
import numpy as np
from sosbox.engine.clusters import connected_components

count, leaf, box, pitch = (float(a) for a in sys.argv[1:])
count = int(count)
side = int(np.ceil(np.sqrt(count / 2)))
grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), axis=-1).reshape(-1, 2)
lo = np.concatenate([grid * pitch, grid * pitch + 1.0])[:count] + 12345.678
hi = lo + leaf
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
tracemalloc.start()
started = time.perf_counter()
labels = connected_components(lo, hi, 1e-9 * box)
elapsed = time.perf_counter() - started
_, traced = tracemalloc.get_traced_memory()
tracemalloc.stop()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"seconds": elapsed, "traced_mb": traced / 2**20,
                  "rss_mb": peak / 1024, "rss_before_mb": base / 1024,
                  "components": int(labels.max()) + 1}))
"""


def measure(count: int, pitch: float) -> dict[str, float] | str:
    """Time and peak memory of one clustering of ``count`` leaves, or why the run failed."""
    args = (count, LEAF_WIDTH, BOX_WIDTH, pitch)
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode:
        return (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[-1]
    result: dict[str, float] = json.loads(done.stdout)
    return result


def main(argv: list[str] | None = None) -> int:
    """Print one markdown row per leaf count."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("counts", nargs="*", type=int, default=list(DEFAULT_COUNTS))
    args = parser.parse_args(argv)
    print(f"leaves of width {LEAF_WIDTH:g} in a box of width {BOX_WIDTH:g} (tol 1e-9 * width)\n")
    print("| layout | leaves | components | time (s) | tracemalloc peak (MB) | peak RSS (MB) |")
    print("|--------|-------:|-----------:|---------:|----------------------:|--------------:|")
    for layout, pitch in LAYOUTS.items():
        for count in args.counts:
            r = measure(count, pitch)
            if isinstance(r, str):
                print(f"| {layout} | {count} | failed: {r[:70]} | | | |")
            else:
                _row(layout, count, r)
    return 0


def _row(layout: str, count: int, r: dict[str, float]) -> None:
    print(
        f"| {layout} | {count} | {r['components']} | {r['seconds']:.3f} | "
        f"{r['traced_mb']:.1f} | {r['rss_mb']:.0f} (base {r['rss_before_mb']:.0f}) |"
    )


if __name__ == "__main__":
    sys.exit(main())
