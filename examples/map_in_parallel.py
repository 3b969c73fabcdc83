"""Map the bundled Plaza1 beacons in two worker processes, and check them against one.

    python examples/map_in_parallel.py

The worker processes of ``map_beacons(..., jobs=2)`` are started by forkserver
(spawn where there is none), and both import this script before they run a
beacon: the mapping must sit under ``if __name__ == "__main__":``, or every
worker would map the beacons again.  Without the guard the mapping stops with
one error saying so.
"""

from __future__ import annotations

from sosbox_range import load_measurements, load_truth, map_beacons, plaza1


def main() -> None:
    d = plaza1()
    data, truth = load_measurements(d.ranges), load_truth(d.beacons)
    options = {"outlier_fraction": 0.1, "error_bound": 4.0, "min_size": 0.01}
    parallel = map_beacons(data, truth=truth, jobs=2, **options)
    for b in parallel.beacons:
        box = None if b.box is None else [list(b.box[0]), list(b.box[1])]
        print(f"beacon {b.id}: {b.status}, box {box!r}, contains truth {b.contains_truth}")
    serial = map_beacons(data, truth=truth, **options)
    same = [b.box for b in parallel.beacons] == [b.box for b in serial.beacons]
    print(f"the same boxes as jobs=1: {same}")


if __name__ == "__main__":
    main()
