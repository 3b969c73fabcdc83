"""Plaza1 with the raw ranges for several --outliers / --error-bound settings.

    python benchmarks/plaza1_settings.py [--min-size 0.01] [--time-budget 60]

Prints a Markdown table: per setting and beacon, the box size [m^2], whether
it contains the surveyed beacon (yes / no; 'in cl. k' when only another
cluster k does), the distance from the box centre to the truth, and the time.
"""

from __future__ import annotations

import argparse

from sosbox_range import MapOptions, load_measurements, load_truth, map_beacons
from sosbox_range.io.measurements import plaza1

OUTLIERS = (0.0, 0.05, 0.1, 0.2)
ERROR_BOUNDS = (0.0, 2.0, 4.0, 6.0)


def cell(b) -> str:  # type: ignore[no-untyped-def]
    if b.box is None:
        return "empty"
    where = "yes" if b.contains_truth else "no"
    if not b.contains_truth and b.truth_cluster is not None:
        where = f"in cl. {b.truth_cluster}"
    flag = "" if b.status in ("ok", "ambiguous") else f" {b.status}"
    return f"{b.size:.3g} / {where} / {b.error:.1f} m{flag}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--min-size", type=float, default=0.01)
    parser.add_argument("--time-budget", type=float, default=60.0, help="seconds per beacon")
    args = parser.parse_args()
    d = plaza1()
    data, truth = load_measurements(d.ranges), load_truth(d.beacons)
    ids = data.ids
    print(
        f"min size {args.min_size:g} m^2, backend auto; cell: size m^2 / contains truth / "
        "error of the centre"
    )
    print()
    print("| outliers | error bound | " + " | ".join(f"B{i}" for i in ids) + " | time [s] |")
    print("|---:|---:|" + "---|" * len(ids) + "---:|")
    for e in ERROR_BOUNDS:
        for frac in OUTLIERS:
            opts = MapOptions.create(
                error_bound=e,
                outlier_fraction=frac,
                min_size=args.min_size,
                time_budget=args.time_budget,
            )
            res = map_beacons(data, opts, truth=truth)
            cells = " | ".join(cell(b) for b in res.beacons)
            print(f"| {frac:g} | {e:g} | {cells} | {res.total:.2f} |", flush=True)


if __name__ == "__main__":
    main()
