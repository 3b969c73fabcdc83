"""One search split into subtrees, searched in two worker processes, merged.

A fine search of one beacon can be too long for one core.  The search runs
its first levels here (``split_search``) until its frontier holds enough
boxes, deals them out to pieces, and each piece is searched to the end in a
worker (``search_piece``); ``finish_split`` merges the results and runs the
passes that need the whole paving (clusters, tightening) once.  The merged
result is exactly the serial one: same leaves, kinds, clusters, best box and
counters.

A worker needs the family and the data besides its piece.  Here it builds
both itself (:func:`problem`, cached per process), so each task ships only
the piece; they would pickle too (a sympy family as its declaration, its
template rebuilt once per process), and a family registered by a plugin can
travel by name: ``sosbox.api.search_split(name, ..., executor=pool)``.
Under the ``spawn`` start method each worker imports this script as a module,
which is why the work is behind ``if __name__ == "__main__"``.

The data: a beacon ranged from 120 robot positions with a bounded error of
0.2 m, 10 % of the ranges replaced by outliers.
"""

from __future__ import annotations

import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor
from functools import cache

import numpy as np
import sympy

import sosbox
import sosbox.api as api
from sosbox.engine.subtree import SubtreePiece

TRUTH = np.array([3.3, -7.1])
INITIAL_BOX = ([-20.0, -20.0], [20.0, 20.0])
SETTINGS = {"outlier_fraction": 0.1, "min_size": 1e-5}
PIECES = 4


@cache
def problem() -> tuple[sosbox.ConstraintFamily, np.ndarray]:
    """The bounded-error range family and the parameter rows (fixed seed)."""
    x, y, px, py, r, e = sympy.symbols("x y px py r e")
    d2 = (x - px) ** 2 + (y - py) ** 2
    family = sosbox.ConstraintFamily(
        "bounded-range2d",
        (x, y),
        (px, py, r, e),
        [((r + e) ** 2 - d2, "ge"), (d2 - (r - e) ** 2, "ge")],  # r - e <= |x - p| <= r + e
    )
    rng = np.random.default_rng(0)
    robots = rng.uniform(-20.0, 20.0, size=(120, 2))
    ranges = np.linalg.norm(robots - TRUTH, axis=1) + rng.uniform(-0.2, 0.2, 120)
    ranges[:12] = rng.uniform(0.0, 40.0, 12)  # outliers
    return family, np.column_stack([robots, ranges, np.full(120, 0.2)])


def search_piece(piece: SubtreePiece) -> sosbox.SearchResult:
    """Runs in a worker: rebuild the family, search the piece's boxes to the end."""
    family, theta = problem()
    return api.search_piece(piece, family, theta, **SETTINGS)


def same_paving(a: sosbox.SearchResult, b: sosbox.SearchResult) -> bool:
    return (
        np.array_equal(a.leaves_lo, b.leaves_lo)
        and np.array_equal(a.leaves_hi, b.leaves_hi)
        and np.array_equal(a.leaf_kinds, b.leaf_kinds)
        and np.array_equal(a.leaf_outliers, b.leaf_outliers)
    )


def main() -> None:
    family, theta = problem()
    serial = sosbox.search(family, theta, INITIAL_BOX, **SETTINGS)

    done = api.split_search(family, theta, INITIAL_BOX, PIECES, **SETTINGS)
    sizes = [len(p) for p in done.pieces]
    largest = max(len(pickle.dumps(p)) for p in done.pieces)
    print(f"split after {done.prefix.stats.levels} levels: {PIECES} pieces of {sizes} boxes")
    print(f"largest piece pickled: {largest / 1024:.1f} kB")

    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(2, mp_context=spawn) as pool:
        results = list(pool.map(search_piece, done.pieces))
    merged = api.finish_split(done, results, family, theta, **SETTINGS)

    best = merged.best
    assert best is not None
    print(f"leaves: serial {serial.n_leaves}, merged {merged.n_leaves}")
    print(f"same leaves as the serial search: {same_paving(merged, serial)}")
    print(f"same clusters and best box: {merged.clusters == serial.clusters}")
    print(f"same counters: {merged.stats == serial.stats}")
    print(f"best box: {best.lo} .. {best.hi}, contains truth: {best.box.contains(TRUTH)}")

    # max_boxes limits the whole search: the pieces share what the first levels left.
    limit = serial.stats.boxes_evaluated // 2
    capped = api.split_search(family, theta, INITIAL_BOX, PIECES, max_boxes=limit, **SETTINGS)
    parts = [api.search_piece(p, family, theta, max_boxes=limit, **SETTINGS) for p in capped.pieces]
    stopped = api.finish_split(capped, parts, family, theta, max_boxes=limit, **SETTINGS)
    assert stopped.stats.boxes_evaluated <= limit
    print(
        f"capped search: stop reason {stopped.stop_reason}, truth covered: "
        f"{stopped.contains(TRUTH)}, {stopped.stats.boxes_evaluated} boxes of max_boxes {limit}"
    )


if __name__ == "__main__":
    main()
