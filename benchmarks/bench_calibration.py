"""The self-calibration targets on Plaza1 (and a synthetic 3D set), measured in one run.

    python benchmarks/bench_calibration.py

Every method sees only the ranges (and, for the calibration, the surveyed
positions of the *other* beacons); the true position of the mapped beacon is
used only to evaluate its box.  All runs are in process (``search_beacon``),
CPU time per beacon with ``time.process_time``.

1. ``--model scale --error-bound 1 --outliers auto``, no calibration, at
   ``--min-size 0.01`` (default) and ``0.003``.  Targets: all 4 inside, each
   box <= 2.5 m^2, centre error <= 0.3 m, <= 10 s CPU per beacon.
2. Leave one out: calibrate on the other three beacons (``E = 1``,
   ``--outliers 0.08``), map the fourth with ``--model scale --calibration``,
   with ``--outliers auto`` and with the fixed fraction 0.08.  Targets: all 4
   inside, each <= 1 m^2, centre error <= 0.15 m, the certified scale
   interval containing the beacon's least-squares scale ``s_ls = sum d r /
   sum r^2`` (``d``: true distance).
3. 3D, synthetic (seeded): true scale 0.934, noise uniform within +-0.95 E,
   10 % gross outliers (ranges 3-25 m long), three beacons, ``--model scale
   --outliers auto``.  Targets: every beacon inside, every certified scale
   interval containing 0.934.
4. Reference: the old settings ``--outliers 0.2 --error-bound 4`` (range
   model, min size 0.01) on Plaza1.
5. The floor of the rule, by brute force (``exact_consistent_set.py``, no
   SOS): on a grid around the truth, the fewest ranges any allowed ``s``
   violates.  Two checks and one figure per beacon of parts 1 and 2:
   every grid point with at most sosbox's budget of violations lies in
   sosbox's surviving leaves (soundness, independently); the grid's fewest
   count is at least sosbox's ``c_min`` (a certified lower bound); and the
   hull of the set that the ``K = 4`` rule gives with the grid's (nearly
   exact) minimum, the size no resolution of the search can beat.

Exit status 1 if a true position falls outside its box (a containment
failure), else 0 (targets not met are reported, not failed).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from exact_consistent_set import consistent_hull, fewest_violations

from sosbox_range import BeaconData, MapOptions, load_measurements, load_truth, search_beacon
from sosbox_range.io.measurements import Measurements, plaza1
from sosbox_range.mapping.calibration import calibrate
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.models.range_models import BoundedError, ScaledRange

E = 1.0
CAL_FRACTION = 0.08
FIXED_FRACTION = 0.08
TRUE_SCALE_3D = 0.934
ORDER = ("5", "6", "0", "1")

failures: list[str] = []
verdicts: list[tuple[str, bool, str]] = []


def timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    t0 = time.process_time()
    out = fn()
    return out, time.process_time() - t0


def mapped(beacon: BeaconData, options: MapOptions, truth: Sequence[float], label: str):
    result, cpu = timed(lambda: search_beacon(beacon, options, truth))
    assert isinstance(result, BeaconResult)
    if not result.contains_truth:
        failures.append(f"{label}: beacon {beacon.id} outside its box")
    return result, cpu


def table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print()


def yes(flag: bool | None) -> str:
    return "yes" if flag else "**no**"


def interval(iv: tuple[float, float] | None) -> str:
    return "-" if iv is None else f"[{iv[0]:.5f}, {iv[1]:.5f}]"


def size(r: BeaconResult) -> float:
    return float("inf") if r.size is None else r.size


def error(r: BeaconResult) -> float:
    return float("inf") if r.error is None else r.error


def verdict(name: str, met: bool, numbers: str) -> None:
    verdicts.append((name, met, numbers))


def least_squares_scale(beacon: BeaconData, truth: Sequence[float]) -> float:
    """``s_ls = sum d r / sum r^2`` with ``d`` the true distance (evaluation only)."""
    d = np.linalg.norm(beacon.positions - np.asarray(truth), axis=1)
    r = beacon.ranges
    return float(np.dot(d, r) / np.dot(r, r))


Mapped = dict[str, tuple[BeaconResult, tuple[float, float]]]


def part1(data: Measurements, truth: dict[str, tuple[float, ...]]) -> Mapped:
    print("**1. `--model scale --error-bound 1 --outliers auto`, no calibration**\n")
    head = ["min size", *(f"B{b}: m² / inside / error / CPU" for b in ORDER), "run CPU [s]"]
    rows = []
    kept: Mapped = {}
    for min_size in (0.01, 0.003):
        opts = MapOptions.create(model=ScaledRange(E), auto_outliers=4.0, min_size=min_size)
        results = [mapped(data.beacon(b), opts, truth[b], f"1 ({min_size})") for b in ORDER]
        if min_size == 0.01:
            kept = {b: (r, (0.8, 1.2)) for b, (r, _) in zip(ORDER, results, strict=True)}
        cells = [
            f"{size(r):.2f} / {yes(r.contains_truth)} / {error(r):.2f} m / {cpu:.1f} s"
            for r, cpu in results
        ]
        rows.append([f"{min_size:g}", *cells, f"{sum(c for _, c in results):.1f}"])
        inside = sum(bool(r.contains_truth) for r, _ in results)
        worst_size = max(size(r) for r, _ in results)
        worst_err = max(error(r) for r, _ in results)
        worst_cpu = max(c for _, c in results)
        met = inside == 4 and worst_size <= 2.5 and worst_err <= 0.3 and worst_cpu <= 10
        verdict(
            f"1. scale + auto, no calibration, min size {min_size:g} "
            "(4 inside, <= 2.5 m², <= 0.3 m, <= 10 s)",
            met,
            f"{inside}/4 inside, largest box {worst_size:.3f} m², largest error "
            f"{worst_err:.2f} m, most CPU {worst_cpu:.1f} s",
        )
    table(head, rows)
    return kept


def part2(data: Measurements, truth: dict[str, tuple[float, ...]]) -> Mapped:
    print(
        f"**2. Leave one out: calibrate on the other three (E = 1, outliers {CAL_FRACTION}), "
        "map with `--model scale --calibration` (min size 0.01)**\n"
    )
    head = ["beacon", "calibration (width, CPU)", "s_ls", "outliers", "m²", "inside", "error"]
    head += ["certified s", "s_ls in it", "CPU [s]"]
    rows = []
    stats: dict[str, list[tuple[BeaconResult, bool]]] = {"auto": [], "fixed": []}
    kept: Mapped = {}
    for b in ORDER:
        others = {k: v for k, v in truth.items() if k != b}
        cal, cal_cpu = timed(lambda others=others: calibrate(data, others, E, CAL_FRACTION))
        s_ls = least_squares_scale(data.beacon(b), truth[b])
        model = ScaledRange(E, (cal.lo, cal.hi))
        for mode, auto, label in (
            ("auto", 4.0, "auto"),
            ("fixed", None, f"{FIXED_FRACTION}"),
        ):
            opts = MapOptions.create(
                model=model, auto_outliers=auto, outlier_fraction=FIXED_FRACTION
            )
            r, cpu = mapped(data.beacon(b), opts, truth[b], f"2 ({mode})")
            s = r.scale
            holds = s is not None and s[0] <= s_ls <= s[1]
            stats[mode].append((r, holds))
            if mode == "auto":
                kept[b] = (r, (cal.lo, cal.hi))
            rows.append(
                [
                    f"B{b}",
                    f"{interval((cal.lo, cal.hi))} ({cal.width:.4f}, {cal_cpu:.2f} s)",
                    f"{s_ls:.5f}",
                    label,
                    f"{size(r):.2f}",
                    yes(r.contains_truth),
                    f"{error(r):.3f} m",
                    interval(s),
                    yes(holds),
                    f"{cpu:.1f}",
                ]
            )
    table(head, rows)
    for mode, label in (("auto", "auto"), ("fixed", f"fixed {FIXED_FRACTION}")):
        got = stats[mode]
        inside = sum(bool(r.contains_truth) for r, _ in got)
        worst_size = max(size(r) for r, _ in got)
        worst_err = max(error(r) for r, _ in got)
        held = sum(h for _, h in got)
        met = inside == 4 and worst_size <= 1.0 and worst_err <= 0.15 and held == 4
        verdict(
            f"2. leave-one-out calibration, outliers {label} "
            "(4 inside, <= 1 m², <= 0.15 m, s_ls in interval)",
            met,
            f"{inside}/4 inside, largest box {worst_size:.3f} m², largest error "
            f"{worst_err:.3f} m, s_ls inside {held}/4",
        )
    return kept


def synthetic_3d(seed: int = 2026, n: int = 300) -> tuple[list[BeaconData], dict[str, Any]]:
    """Three beacons, a 3D path; ranges ``(d + u) / s``, ``|u| <= 0.95 E``, 10 % long outliers."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    path = np.column_stack(
        [
            30 * np.cos(6 * np.pi * t),
            30 * np.sin(4 * np.pi * t),
            2 + 12 * (0.5 - 0.5 * np.cos(10 * np.pi * t)),
        ]
    )
    beacons = {"A": (5.0, -8.0, 3.0), "B": (-12.0, 15.0, 8.0), "C": (20.0, 18.0, 1.0)}
    out = []
    for bid, x in beacons.items():
        pos = path + rng.normal(0.0, 0.01, path.shape)
        d = np.linalg.norm(pos - np.asarray(x), axis=1)
        r = (d + rng.uniform(-0.95 * E, 0.95 * E, n)) / TRUE_SCALE_3D
        bad = rng.choice(n, n // 10, replace=False)
        r[bad] = (d[bad] + rng.uniform(3.0, 25.0, bad.size)) / TRUE_SCALE_3D
        out.append(BeaconData(bid, pos, r))
    return out, beacons


def part3() -> None:
    beacons, truth = synthetic_3d()
    print(
        f"**3. Synthetic 3D (seed 2026, {len(beacons[0])} ranges per beacon, true s "
        f"{TRUE_SCALE_3D}, noise within ±0.95 E, 10 % outliers): `--model scale "
        "--error-bound 1 --outliers auto --min-size 0.03`**\n"
    )
    opts = MapOptions.create(model=ScaledRange(E), auto_outliers=4.0, min_size=0.03)
    rows = []
    inside = held = 0
    for b in beacons:
        r, cpu = mapped(b, opts, truth[b.id], "3")
        s = r.scale
        ok = s is not None and s[0] <= TRUE_SCALE_3D <= s[1]
        inside += bool(r.contains_truth)
        held += ok
        tol = r.budget["tolerated"] if r.budget else "-"
        rows.append(
            [
                b.id,
                f"{size(r):.2f}",
                yes(r.contains_truth),
                f"{error(r):.2f} m",
                interval(s),
                yes(ok),
                f"{tol} of {len(b)}",
                f"{cpu:.1f}",
            ]
        )
    table(
        ["beacon", "m³", "inside", "error", "certified s", "0.934 in it", "tolerated", "CPU [s]"],
        rows,
    )
    n = len(beacons)
    verdict(
        "3. synthetic 3D (every beacon inside, s interval contains 0.934)",
        inside == n and held == n,
        f"{inside}/{n} inside, true scale inside {held}/{n}",
    )


def part4(data: Measurements, truth: dict[str, tuple[float, ...]]) -> None:
    print("**4. Reference: old settings `--outliers 0.2 --error-bound 4` (range model)**\n")
    opts = MapOptions.create(model=BoundedError(4.0), outlier_fraction=0.2, min_size=0.01)
    rows = []
    for b in ORDER:
        r, cpu = mapped(data.beacon(b), opts, truth[b], "4")
        rows.append(
            [f"B{b}", f"{size(r):.2f}", yes(r.contains_truth), f"{error(r):.2f} m", f"{cpu:.1f}"]
        )
    table(["beacon", "m²", "inside", "error", "CPU [s]"], rows)


def part5(data: Measurements, truth: dict[str, tuple[float, ...]], runs: dict[str, Mapped]) -> None:
    print("**5. Brute-force reference (grid, no SOS): sosbox's box against the consistent set**\n")
    head = ["run", "beacon", "sosbox c_min / budget", "grid fewest", "grid points outside sosbox"]
    head += ["sosbox box m²", "grid hull at sosbox's budget", "K = 4 rule on the grid's fewest"]
    rows, lost, rule_sizes = [], 0, {name: [] for name in runs}
    for name, mapped_run in runs.items():
        half, step = (1.8, 0.025) if name.startswith("1") else (1.2, 0.02)
        for b, (r, scale) in mapped_run.items():
            beacon, centre = data.beacon(b), np.asarray(truth[b])
            assert r.budget is not None and r.search is not None
            same = consistent_hull(
                beacon.positions, beacon.ranges, E, scale, centre, half, step, r.outliers_tolerated
            )
            rule = consistent_hull(beacon.positions, beacon.ranges, E, scale, centre, half, step)
            outside = _grid_points_outside(r, beacon, scale, centre, half, step)
            lost += outside
            rule_sizes[name].append(rule.area)
            edge = " (window edge)" if same.at_window_edge or rule.at_window_edge else ""
            rows.append(
                [
                    name,
                    f"B{b}",
                    f"{r.budget['c_min']} / {r.outliers_tolerated}",
                    f"{same.fewest}",
                    f"{outside}",
                    f"{size(r):.2f}",
                    f"{same.area:.2f} m²",
                    f"{rule.area:.2f} m² (c = {rule.fewest}, budget {rule.tolerated}){edge}",
                ]
            )
            if same.fewest < r.budget["c_min"]:
                failures.append(f"5: beacon {b}: grid fewest {same.fewest} < c_min")
    table(head, rows)
    if lost:
        failures.append(f"5: {lost} consistent grid points outside sosbox's leaves")
    for name, sizes in rule_sizes.items():
        print(f"- {name}: the rule's own floor, largest box {max(sizes):.2f} m²")
    print()


def _grid_points_outside(
    r: BeaconResult,
    beacon: BeaconData,
    scale: tuple[float, float],
    centre: np.ndarray,
    half: float,
    step: float,
) -> int:
    """Grid points with at most sosbox's budget of violations that no surviving leaf holds."""
    assert r.search is not None
    axis = np.arange(-half, half + step / 2, step)
    mesh = np.meshgrid(*(c + axis for c in centre), indexing="ij")
    points = np.stack([m.ravel() for m in mesh], axis=1)
    counts = fewest_violations(points, beacon.positions, beacon.ranges, E, scale)
    plane = r.search.project(range(beacon.dim))
    return sum(not plane.contains(p) for p in points[counts <= r.outliers_tolerated])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    d = plaza1()
    data = load_measurements(d.ranges)
    truth = load_truth(d.beacons)
    print(f"Plaza1: {len(data.beacons)} beacons, {data.n_measurements} ranges, E = {E:g} m\n")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    no_calibration = part1(data, truth)
    leave_one_out = part2(data, truth)
    part3()
    part4(data, truth)
    part5(
        data,
        truth,
        {"1 (no calibration)": no_calibration, "2 (leave one out, auto)": leave_one_out},
    )
    print("**Targets**\n")
    for name, met, numbers in verdicts:
        print(f"- {'MET' if met else 'NOT MET'}: {name}: {numbers}")
    print(
        f"\ntotal: {time.process_time() - cpu0:.1f} s CPU, {time.perf_counter() - wall0:.1f} s wall"
    )
    if failures:
        print("\nCONTAINMENT FAILURES: " + "; ".join(failures))
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
