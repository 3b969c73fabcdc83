"""``sosbox locate`` against the issue's targets: containment, ATE, box area, CPU per epoch.

    python benchmarks/bench_locate.py [--m3500 DIR] [--quick] [--jobs N] [--sweep]

Every case is the whole ``sosbox locate`` command in a subprocess (``--truth``
scores it); the figures are read from its JSON (``evaluation``; CPU per epoch
is ``timing.per_epoch``, the process time of the localization itself).

* Plaza1 (bundled), surveyed beacons, ``--error-bound 1``: ``--odometry`` with
  ``--scale 0.934`` (a scale inside every interval ``sosbox map`` certifies for
  the four beacons; the table's header prints those intervals), ``--odometry``
  with ``--calibration`` from ``sosbox calibrate --error-bound auto``, and
  ``--speed 2`` for comparison (no targets).
* Plaza1 with the beacons as the boxes of the bare ``sosbox map RANGES
  --trajectory T``, ``--odometry --scale 0.934``.
* M3500 heavy-tailed, multimodal and skewed (``--m3500 DIR`` holding
  ``M3500_{...}_Input.txt`` and ``M3500_GT.txt``; skipped if not given): the
  beacons of the range lines, the odometry of the same file, ``--error-bound 1``.

``--quick`` puts an epoch every 10th range time (``--every``: ten times the
median step between range times), else every range time.  On Plaza1 that
grid also lands in the gaps between ranges (epochs boxed by their neighbours
only), which inflates the ATE: take the ATE from a full run.  ``--sweep`` also
runs M3500 heavy-tailed with ``--window`` 2, 3, 5 and ``--error-bound`` 0.5,
1, 2 (figures only).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

PLAZA1 = Path(__file__).resolve().parents[1] / "plugins/sosbox-range/src/sosbox_range/data/plaza1"
M3500_SETS = ("heavy-tailed", "multimodal", "skewed")
PLAZA1_SCALE = 0.934


@dataclass(frozen=True)
class Target:
    """A figure of the evaluation and the bound it must meet."""

    label: str
    value: Callable[[dict[str, Any]], float]
    text: str
    ok: Callable[[float], bool]


def contained(least: float) -> Target:
    return Target(
        "contained %",
        lambda d: 100 * d["evaluation"]["contained_fraction"],
        f">= {least:g}",
        lambda v: v >= least,
    )


def at_most(label: str, value: Callable[[dict[str, Any]], float], most: float) -> Target:
    return Target(label, value, f"<= {most:g}", lambda v: v <= most)


def ate(d: dict[str, Any]) -> float:
    return float(d["evaluation"]["ate"])


def median_area(d: dict[str, Any]) -> float:
    return float(d["evaluation"]["median_area"])


def ms_per_epoch(d: dict[str, Any]) -> float:
    return 1000 * float(d["timing"]["per_epoch"])


def misses_with_assumptions_met(d: dict[str, Any]) -> float:
    return float(d["evaluation"]["missed_with_assumptions_met"])


def violated(d: dict[str, Any]) -> float:
    return float(sum(1 for e in d["epochs"] if e.get("assumption_violated")))


FIGURES: list[tuple[str, Callable[[dict[str, Any]], float]]] = [
    ("contained %", lambda d: 100 * d["evaluation"]["contained_fraction"]),
    ("ATE m", ate),
    ("median area m2", median_area),
    ("CPU ms/epoch", ms_per_epoch),
]


@dataclass(frozen=True)
class Case:
    """One ``sosbox locate`` run and the targets it is held to."""

    name: str
    args: list[str]
    targets: list[Target]


def sosbox(args: Sequence[str]) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "sosbox.cli.main", *args]
    return subprocess.run(cmd, capture_output=True, text=True, check=False)


def range_step(path: Path) -> float:
    """The median step between distinct range times of a CSV or libRSF log."""
    times: list[float] = []
    with path.open() as fh:
        if path.suffix == ".csv":
            times = [float(row["t"]) for row in csv.DictReader(fh)]
        else:
            times = [float(w[1]) for w in (line.split() for line in fh) if w and w[0] == "range2"]
    return float(np.median(np.diff(np.unique(times))))


def run_case(case: Case, out: Path, every: float | None) -> dict[str, Any] | str:
    json_path = out / f"{case.name.replace(' ', '_').replace('/', '_')}.json"
    args = ["locate", *case.args, "-o", str(json_path), "--quiet"]
    if every is not None:
        args += ["--every", f"{every:g}"]
    done = sosbox(args)
    if done.returncode not in (0, 1):
        return f"exit {done.returncode}: {done.stderr.strip()}"
    doc: dict[str, Any] = json.loads(json_path.read_text())
    return doc


def prepare_plaza1(out: Path) -> tuple[Path, Path, str]:
    """``sosbox calibrate`` and ``sosbox map`` on Plaza1: the calibration, the map, a note."""
    ranges, beacons, trajectory = (
        PLAZA1 / f for f in ("ranges.csv", "beacons.csv", "trajectory.csv")
    )
    cal, mapped = out / "cal.json", out / "map.json"
    for args in (
        ["calibrate", str(ranges), "--beacons", str(beacons), "--trajectory", str(trajectory),
         "--error-bound", "auto", "-o", str(cal), "--quiet"],
        ["map", str(ranges), "--trajectory", str(trajectory), "-o", str(mapped), "--quiet"],
    ):  # fmt: skip
        done = sosbox(args)
        if done.returncode != 0:
            raise SystemExit(f"sosbox {args[0]} failed: {done.stderr.strip()}")
    scale = json.loads(cal.read_text())["scale"]
    intervals = {
        b["id"]: (b["scale"]["lo"], b["scale"]["hi"])
        for b in json.loads(mapped.read_text())["beacons"]
        if b.get("scale")
    }
    inside = all(lo <= PLAZA1_SCALE <= hi for lo, hi in intervals.values())
    listed = ", ".join(f"{b} [{lo:.4f}, {hi:.4f}]" for b, (lo, hi) in sorted(intervals.items()))
    note = (
        f"sosbox map's scale intervals: {listed}; --scale {PLAZA1_SCALE} is "
        f"{'inside every one' if inside else 'NOT inside all of them'}\n"
        f"sosbox calibrate --error-bound auto: s in [{scale['lo']:.6f}, {scale['hi']:.6f}]"
    )
    return cal, mapped, note


def plaza1_cases(cal: Path, mapped: Path) -> list[Case]:
    ranges, beacons, trajectory = (
        PLAZA1 / f for f in ("ranges.csv", "beacons.csv", "trajectory.csv")
    )
    common = [str(ranges), "--error-bound", "1", "--truth", str(trajectory)]
    odometry = ["--odometry", str(PLAZA1 / "odometry.csv")]
    scale = ["--scale", str(PLAZA1_SCALE)]
    surveyed = ["--beacons", str(beacons)]
    full = [
        contained(99.5),
        at_most("ATE m", ate, 0.42),
        at_most("median area m2", median_area, 25),
        at_most("CPU ms/epoch", ms_per_epoch, 50),
    ]
    return [
        Case("Plaza1 surveyed odometry scale 0.934", [*common, *surveyed, *odometry, *scale], full),
        Case(
            "Plaza1 surveyed odometry calibration",
            [*common, *surveyed, *odometry, "--calibration", str(cal)],
            full,
        ),
        Case(
            "Plaza1 surveyed speed 2 scale 0.934", [*common, *surveyed, "--speed", "2", *scale], []
        ),
        Case(
            "Plaza1 mapped odometry scale 0.934",
            [*common, "--beacons", str(mapped), *odometry, *scale],
            [contained(99.5)],
        ),
    ]


def m3500_args(root: Path, which: str, extra: Sequence[str] = ()) -> list[str]:
    data = root / f"M3500_{which}_Input.txt"
    return [str(data), "--odometry", str(data), "--truth", str(root / "M3500_GT.txt"), *extra]


def m3500_cases(root: Path) -> list[Case]:
    targets = [
        contained(99),
        at_most("misses w/ assumptions met", misses_with_assumptions_met, 0),
        at_most("ATE m", ate, 0.45),
        at_most("median area m2", median_area, 15),
        at_most("CPU ms/epoch", ms_per_epoch, 40),
    ]
    return [
        Case(f"M3500 {w}", m3500_args(root, w, ["--error-bound", "1"]), targets) for w in M3500_SETS
    ]


def sweep_cases(root: Path) -> list[Case]:
    cases = []
    for window in (2, 3, 5):
        for bound in (0.5, 1, 2):
            extra = ["--window", f"{window:g}", "--error-bound", f"{bound:g}"]
            cases.append(
                Case(
                    f"heavy-tailed W {window:g} E {bound:g}",
                    m3500_args(root, "heavy-tailed", extra),
                    [],
                )
            )
    return cases


def rows(case: Case, doc: dict[str, Any] | str) -> list[str]:
    if isinstance(doc, str):
        return [f"{case.name:<40} FAILED TO RUN: {doc}"]
    ev = doc["evaluation"]
    head = (
        f"{case.name:<40} {ev['epochs']:>5} epochs, {ev['missed']} missed "
        f"({ev['missed_with_assumptions_met']} with assumptions met), "
        f"{violated(doc):.0f} with assumption_violated"
    )
    out = [head]
    shown = {t.label for t in case.targets}
    for t in case.targets:
        v = t.value(doc)
        out.append(
            f"    {t.label:<28}{v:>10.3f}   target {t.text:<10} {'PASS' if t.ok(v) else 'FAIL'}"
        )
    for label, value in FIGURES:
        if label not in shown:
            out.append(f"    {label:<28}{value(doc):>10.3f}")
    return out


def sweep_row(case: Case, doc: dict[str, Any] | str) -> str:
    if isinstance(doc, str):
        return f"{case.name:<28} FAILED TO RUN: {doc}"
    ev = doc["evaluation"]
    met = ev["missed_with_assumptions_met"]
    return (
        f"{case.name:<28}{100 * ev['contained_fraction']:>8.2f}{met:>6}"
        f"{violated(doc):>6.0f}{ev['ate']:>8.3f}{ev['median_area']:>9.2f}{ms_per_epoch(doc):>8.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m3500", type=Path, help="directory of the M3500 files (default: skip)")
    parser.add_argument("--quick", action="store_true", help="an epoch every 10th range time")
    parser.add_argument("--jobs", type=int, default=1, help="cases run at once (default 1)")
    parser.add_argument(
        "--sweep", action="store_true", help="M3500 heavy-tailed --window/--error-bound grid"
    )
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        cal, mapped, note = prepare_plaza1(out)
        cases = plaza1_cases(cal, mapped)
        every: dict[str, float | None] = {c.name: None for c in cases}
        if args.quick:
            step = 10 * range_step(PLAZA1 / "ranges.csv")
            every = {c.name: step for c in cases}
        if args.m3500 is not None:
            m3500 = m3500_cases(args.m3500)
            step = 10 * range_step(args.m3500 / "M3500_heavy-tailed_Input.txt")
            every.update({c.name: step if args.quick else None for c in m3500})
            cases += m3500
        sweep = sweep_cases(args.m3500) if args.sweep and args.m3500 is not None else []
        sweep_every = (
            10 * range_step(args.m3500 / "M3500_heavy-tailed_Input.txt") if sweep else None
        )
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            docs = list(pool.map(lambda c: run_case(c, out, every[c.name]), cases))
            swept = list(pool.map(lambda c: run_case(c, out, sweep_every), sweep))

    mode = "quick: an epoch every 10th range time" if args.quick else "full: every range time"
    print(f"sosbox locate benchmark ({mode})")
    print(note)
    if args.quick:
        print(
            "quick: the --every grid puts Plaza1 epochs inside the ranges' gaps (boxes from the "
            "neighbours only, estimates interpolated), so its ATE is far above a full run's"
        )
    print()
    for case, doc in zip(cases, docs, strict=True):
        print("\n".join(rows(case, doc)))
    if args.m3500 is None:
        print("M3500: skipped (no --m3500 DIR)")
    if swept:
        print()
        print("M3500 heavy-tailed, quick, --window W and --error-bound E (no targets):")
        print(
            f"{'setting':<28}{'cont %':>8}{'met':>6}{'viol':>6}{'ATE':>8}{'med m2':>9}{'ms/ep':>8}"
        )
        for case, doc in zip(sweep, swept, strict=True):
            print(sweep_row(case, doc))


if __name__ == "__main__":
    main()
