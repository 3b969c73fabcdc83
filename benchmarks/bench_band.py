"""The band, resolution and point estimate chosen from the data, per data set and beacon.

    python benchmarks/bench_band.py [--search] [--time-budget 60]

Per beacon: sigma_hat and E of the beacon's own robust fit (and E from the
surveyed beacon), the chosen min_size and s resolution, the time to choose
them, and the units warnings per data set.  With ``--search`` it also runs
the scale-model search with the chosen band and resolution (``--outliers
auto``) and prints the box size, whether it holds the truth, the distance of
its centre and of the point estimate inside it to the truth, the leaf count
and the time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "plugins/sosbox-range/tests/support"))

import band_sets

from sosbox_range.io.measurements import BeaconData, load_measurements, load_truth, plaza1
from sosbox_range.mapping.band import band_from_fit, band_from_surveyed
from sosbox_range.mapping.leaf_resolution import choose_resolution
from sosbox_range.mapping.point_estimate import estimate_in_box
from sosbox_range.mapping.units import check_units
from sosbox_range.models.range_models import ScaledRange

SCALE = (0.8, 1.2)


def sets() -> list[tuple[str, tuple[BeaconData, ...], dict[str, tuple[float, ...]]]]:
    d = plaza1()
    m = load_measurements(d.ranges)
    out = [("plaza1", m.beacons, load_truth(d.beacons))]
    for s in (
        band_sets.noise_free(2),
        band_sets.noise_free(3),
        band_sets.room(),
        band_sets.noisy(0.2, outliers={"1": 0.25}),
        band_sets.centimetres(),
    ):
        out.append((s.name, s.beacons, s.truth))
    return out


def search(
    beacon: BeaconData, e: float, min_size: float, s_res: float, budget: float | None
) -> tuple[object, float]:
    from sosbox_range.mapping.options import MapOptions
    from sosbox_range.mapping.search import search_beacon

    model = ScaledRange(e, SCALE, s_res)
    opts = MapOptions.create(model=model, auto_outliers=4, min_size=min_size, time_budget=budget)
    t = time.process_time()
    result = search_beacon(beacon, opts)
    return result, time.process_time() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--search", action="store_true", help="run the searches too")
    parser.add_argument("--time-budget", type=float, default=60.0, help="seconds per beacon")
    args = parser.parse_args()
    head = "| set | beacon | sigma | E (fit) | E (surveyed) | min_size | s res | choose s |"
    if args.search:
        head += " box | truth in | centre err | estimate err | leaves | CPU s |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for name, beacons, truth in sets():
        for b in beacons:
            t = time.process_time()
            band = band_from_fit(b, SCALE)
            lo, hi = ScaledRange(band.error_bound, SCALE).default_box(b.positions, b.ranges, 0)
            res = choose_resolution(band.error_bound, b.ranges, (lo[:-1], hi[:-1]), SCALE)
            took = time.process_time() - t
            surveyed = band_from_surveyed([b], truth, SCALE).error_bound
            row = (
                f"| {name} | {b.id} | {band.sigma:.3g} | {band.error_bound:.3g} | "
                f"{surveyed:.3g} | {res.min_size:.3g} | {res.scale_resolution:.3g} | {took:.3f} |"
            )
            if args.search:
                assert res.scale_resolution is not None
                r, cpu = search(
                    b, band.error_bound, res.min_size, res.scale_resolution, args.time_budget
                )
                row += _searched(b, r, band.error_bound, truth[b.id], cpu)
            print(row, flush=True)
        warnings = check_units(beacons).warnings
        print(f"|   | units: {len(warnings)} warning(s) {warnings[:1]} |")


def _searched(b: BeaconData, r: object, e: float, truth: tuple[float, ...], cpu: float) -> str:
    box = getattr(r, "box", None)
    leaves = getattr(r, "leaves", 0)
    if box is None:
        return f" empty | - | - | - | {leaves} | {cpu:.1f} |"
    lo, hi = (np.asarray(c) for c in box)
    x = np.asarray(truth)
    inside = bool(np.all(lo <= x) and np.all(x <= hi))
    s_interval = getattr(r, "unknowns", {}).get("s")
    est = estimate_in_box(b, lo, hi, e, tuple(s_interval) if s_interval else SCALE)
    centre_err = float(np.linalg.norm((lo + hi) / 2 - x))
    est_err = float(np.linalg.norm(np.asarray(est.point) - x))
    return (
        f" {float(np.prod(hi - lo)):.3g} | {'yes' if inside else 'no'} | {centre_err:.3f} | "
        f"{est_err:.3f} | {leaves} | {cpu:.1f} |"
    )


if __name__ == "__main__":
    main()
