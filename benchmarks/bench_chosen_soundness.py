"""The data-chosen settings against a brute-force grid: is any consistent point outside?

    python benchmarks/bench_chosen_soundness.py [--sets plaza1,outdoor,...] [--max-beacons 5]
        [--points 40000]

For bundled Plaza1 and the synthetic yardstick sets of
``plugins/sosbox-range/tests/support/travel_sets.py``, each beacon is mapped
with the options of ``sosbox map --model scale --error-bound auto`` (band,
resolution and budget chosen from its data, tightening, point estimate).
Then :func:`exact_consistent_set.fewest_violations` counts the fewest ranges
any ``s`` of the scale interval violates at the chosen band ``E``, at every
point of two grids (about ``--points`` points each): a window around the
beacon's hull (its half width plus ``2 E`` beyond each side) and the hull
itself at a finer step, plus the witness of ``c_hi`` and the point estimate
(a narrow band's consistent set is too thin for a grid).  Per beacon the
table shows: the chosen ``E``, ``tolerated`` and the bracket, the box area
(volume), the hull of the consistent points found (count ``<= tolerated``;
"edge" when one is at the window's edge), how many there are, how many lie
outside every surviving cluster (must be 0) and outside every surviving leaf
(must be 0), and the truth's count (best ``s`` at the true position; at the
generator's ``s`` too for the synthetic sets) against the budget.  Exit status 1 when a
consistent grid point, or a truth meeting its budget, lies outside.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "plugins/sosbox-range/tests/support"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import travel_sets
from chosen_checks import SCALE_INTERVAL, auto_options, grid, membership, violated_at
from exact_consistent_set import fewest_violations

from sosbox_range import BeaconData, load_measurements, load_truth
from sosbox_range.io.measurements import plaza1
from sosbox_range.mapping.search import search_beacon

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Beacon:
    """A beacon to map: its data, truth and (synthetic sets) the true scale."""

    source: str
    data: BeaconData
    truth: FloatArray
    scale: float | None


def beacons(name: str, limit: int) -> list[Beacon]:
    """The first ``limit`` beacons of Plaza1 or of a travel set."""
    if name == "plaza1":
        d = plaza1()
        data, truth = load_measurements(d.ranges), load_truth(d.beacons)
        return [
            Beacon(name, b, np.asarray(truth[b.id], dtype=np.float64), None)
            for b in data.beacons[:limit]
        ]
    ts = travel_sets.generate(name)
    scale = float(ts.assumptions["scale"])  # type: ignore[arg-type]
    out = []
    for b in list(ts.truth)[:limit]:
        pos, r = ts.per_beacon(b)
        out.append(Beacon(name, BeaconData(b, pos, r), np.asarray(ts.truth[b]), scale))
    return out


def check(beacon: Beacon, points_wanted: int) -> tuple[str, bool]:
    """One table row for ``beacon`` and whether it is sound."""
    data = beacon.data
    started = time.process_time()
    res = search_beacon(data, auto_options(), truth=tuple(beacon.truth))
    cpu = time.process_time() - started
    head = f"| {beacon.source} | {data.id} | {len(data)} | {res.status} "
    budget, chosen = res.budget or {}, res.chosen or {}
    tolerated = budget.get("tolerated")
    if res.hull is None or tolerated is None or "error_bound" not in chosen:
        return head + f"| - | {tolerated} | - | - | - | - | - | - | {cpu:.1f} |", True
    e = float(chosen["error_bound"]["value"])
    lo, hi = np.asarray(res.hull[0]), np.asarray(res.hull[1])
    margin = 0.5 * (hi - lo) + 2 * e
    g_lo, g_hi = lo - margin, hi + margin
    step = float(np.prod(g_hi - g_lo) / points_wanted) ** (1 / data.dim)
    inner = 0.05 * (hi - lo)
    fine = float(np.prod(hi - lo + 2 * inner) / points_wanted) ** (1 / data.dim)
    # The window around the hull, the hull itself at a finer step, and the points the
    # pipeline itself fitted (the witness, the estimate): a narrow band's set is thin.
    fitted = [budget["witness"]["x"], *([] if res.point is None else [res.point["point"]])]
    points = np.vstack([grid(g_lo, g_hi, step), grid(lo - inner, hi + inner, fine), fitted])
    counts = fewest_violations(points, data.positions, data.ranges, e, SCALE_INTERVAL)
    consistent = points[counts <= tolerated]
    kept = membership(res, consistent)
    outside_clusters = int(np.sum(~kept.in_cluster))
    outside_leaves = int(np.sum(~kept.in_leaf))
    if consistent.size:
        c_lo, c_hi = consistent.min(axis=0), consistent.max(axis=0)
        hull = f"{float(np.prod(c_hi - c_lo)):.3g}"
        edge = np.any(consistent <= g_lo + step / 2) or np.any(consistent >= g_hi - step / 2)
        hull += " (edge)" if edge else ""
    else:
        hull = "0 (none)"
    x = beacon.truth[None, :]
    own = int(fewest_violations(x, data.positions, data.ranges, e, SCALE_INTERVAL)[0])
    truth = f"{own}"
    truth_kept = membership(res, x).in_cluster[0]
    sound = outside_clusters == 0 and outside_leaves == 0 and (own > tolerated or truth_kept)
    if beacon.scale is not None:
        at_s = int(violated_at(x, beacon.scale, data.positions, data.ranges, e)[0])
        truth += f" / {at_s} at s={beacon.scale:.3f}"
        if at_s <= tolerated:
            sound &= bool(membership(res, np.array([[*beacon.truth, beacon.scale]])).in_leaf[0])
    met = "met" if own <= tolerated else "NOT met"
    row = (
        f"| {e:.3g} | {tolerated} (c {budget['c_lo']}..{budget['c_hi']}) | {res.size:.3f} "
        f"| {hull} | {consistent.shape[0]} of {points.shape[0]} (steps {step:.3g}, {fine:.3g}) "
        f"| {outside_clusters} | {outside_leaves} | {truth} vs {tolerated}: {met}, "
        f"{'kept' if truth_kept else 'OUTSIDE'} | {cpu:.1f} |"
    )
    return head + row, sound


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", default=",".join(["plaza1", *travel_sets.TARGET_SETS]))
    parser.add_argument("--max-beacons", type=int, default=5, help="per set (Plaza1: 4 at most)")
    parser.add_argument("--points", type=int, default=40_000, help="grid points per beacon")
    args = parser.parse_args()
    print("sosbox map --model scale --error-bound auto (tightened), against a brute-force grid")
    print()
    print(
        "| set | beacon | N | status | E | tolerated (c_lo..c_hi) | box m^2/m^3 | grid hull "
        "| consistent grid points | outside clusters | outside leaves | truth's count | CPU s |"
    )
    print("|---|---|---:|---|---:|---|---:|---:|---|---:|---:|---|---:|")
    started = time.perf_counter()
    bad = 0
    for name in args.sets.split(","):
        limit = max(args.max_beacons, 4) if name == "plaza1" else args.max_beacons
        for beacon in beacons(name, limit):
            row, sound = check(beacon, args.points)
            bad += not sound
            print(row, flush=True)
    print()
    print(f"{bad} unsound beacon(s); {time.perf_counter() - started:.0f} s wall")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
