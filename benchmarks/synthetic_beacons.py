"""A seeded synthetic data set of many 2D beacons, for the scale-out benchmark and tests.

    python benchmarks/synthetic_beacons.py OUT_DIR [--beacons 200] [--seed 12]

writes ``OUT_DIR/ranges.csv`` (the measurement CSV of docs/range-mapping.md)
and ``OUT_DIR/beacons.csv`` (the true positions).  From Python,
:func:`generate` returns the same data in memory.

The beacons are placed uniformly at random on a square of ``40 sqrt(N)``
metres a side, so the density does not depend on ``N``; the robot drives a
lawnmower sweep over it, 20 m between the rows, and measures a beacon from
every position within :data:`REACH` of it, thinned to at most
:data:`PER_BEACON` ranges (200 beacons: about 3000 ranges).  Each range is
the true distance plus a uniform error in ``[-ERROR, ERROR]``; a share
:data:`OUTLIER_SHARE` of them read long by 5-30 m (non-line-of-sight).  Map
them with ``error_bound=ERROR`` and ``outlier_fraction=OUTLIER_FRACTION``.
"""

from __future__ import annotations

import argparse
import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sosbox_range import BeaconData, Measurements

#: Measured beacons are within this distance of the robot [m].
REACH = 45.0
#: At most this many ranges per beacon.
PER_BEACON = 16
#: Half-width of the range error [m].
ERROR = 0.5
#: Share of the ranges that read long by 5-30 m.
OUTLIER_SHARE = 0.05
#: The outlier fraction to map with: room for the outliers and their spread.
OUTLIER_FRACTION = 0.2
#: Robot positions per metre along the sweep.
SAMPLING = 0.5


@dataclass(frozen=True)
class SyntheticSet:
    """The generated measurements, the true beacon positions and the robot path."""

    measurements: Measurements
    truth: dict[str, tuple[float, ...]]
    path: NDArray[np.float64]

    @property
    def n_ranges(self) -> int:
        """Total number of ranges."""
        return self.measurements.n_measurements

    @property
    def n_outliers(self) -> int:
        """Ranges more than ``ERROR`` from the true distance."""
        count = 0
        for b in self.measurements.beacons:
            true = np.linalg.norm(b.positions - np.asarray(self.truth[b.id]), axis=1)
            count += int(np.sum(np.abs(b.ranges - true) > ERROR))
        return count


def sweep(side: float) -> NDArray[np.float64]:
    """A lawnmower path over ``[0, side]^2``: rows 20 m apart, :data:`SAMPLING` points per metre."""
    rows = np.arange(0.0, side + 1e-9, 20.0)
    xs = np.linspace(0.0, side, max(int(side * SAMPLING), 2))
    points = [
        np.column_stack([xs[::-1] if k % 2 else xs, np.full_like(xs, y)])
        for k, y in enumerate(rows)
    ]
    return np.concatenate(points)


def generate(n_beacons: int = 200, seed: int = 12) -> SyntheticSet:
    """``n_beacons`` beacons measured along a sweep, seeded (the same data for the same seed)."""
    rng = np.random.default_rng(seed)
    side = 40.0 * np.sqrt(n_beacons)
    path = sweep(side)
    beacons = []
    truth: dict[str, tuple[float, ...]] = {}
    for k in range(n_beacons):
        position = rng.uniform(0.0, side, size=2)
        distance = np.linalg.norm(path - position, axis=1)
        seen = np.flatnonzero(distance <= REACH)
        if len(seen) > PER_BEACON:
            seen = np.sort(rng.choice(seen, size=PER_BEACON, replace=False))
        ranges = distance[seen] + rng.uniform(-ERROR, ERROR, size=len(seen))
        outliers = rng.random(len(seen)) < OUTLIER_SHARE
        ranges[outliers] += rng.uniform(5.0, 30.0, size=int(outliers.sum()))
        beacons.append(BeaconData(str(k), path[seen], np.abs(ranges)))
        truth[str(k)] = (float(position[0]), float(position[1]))
    source = f"synthetic({n_beacons} beacons, seed {seed})"
    return SyntheticSet(Measurements(source, 2, tuple(beacons)), truth, path)


def write(data: SyntheticSet, out: Path) -> tuple[Path, Path]:
    """Write ``ranges.csv`` and ``beacons.csv`` into ``out``; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    ranges, truth = out / "ranges.csv", out / "beacons.csv"
    with ranges.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["beacon_id", "robot_x", "robot_y", "range"])
        for b in data.measurements.beacons:
            for p, r in zip(b.positions, b.ranges, strict=True):
                w.writerow([b.id, repr(float(p[0])), repr(float(p[1])), repr(float(r))])
    with truth.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["beacon_id", "x", "y"])
        for k, (x, y) in data.truth.items():
            w.writerow([k, repr(x), repr(y)])
    return ranges, truth


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="directory for ranges.csv and beacons.csv")
    parser.add_argument("--beacons", type=int, default=200)
    parser.add_argument("--seed", type=int, default=12)
    args = parser.parse_args()
    data = generate(args.beacons, args.seed)
    ranges, truth = write(data, args.out)
    print(
        f"{ranges}: {len(data.measurements.beacons)} beacons, {data.n_ranges} ranges "
        f"({data.n_outliers} outliers); truth in {truth}; map with --error-bound {ERROR} "
        f"--outliers {OUTLIER_FRACTION}"
    )


if __name__ == "__main__":
    main()
