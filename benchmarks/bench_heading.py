"""The formulations of the heading for ``sosbox locate``, side by side on Plaza1.

    python benchmarks/bench_heading.py [--epochs N] [--pose-epochs N] [--clarabel-epochs N]
                                       [--window W] [--full] [--full-epochs N]

Plaza1 (bundled): surveyed beacons, its odometry, ``--scale 0.934
--error-bound 1``, ``min_size`` 0.1 m^2, the auto budget (K = 1).  ``N``
epochs (default 200) at range times spread evenly over the run; each
option boxes each epoch on its own (no tube):

* (a) heading-free: today's search (``search_epoch``: the engine,
  ``range2d-bounded``, separable), the odometry's distance as a disc;
* (b) the pose family in ``(x, y, cos, sin)`` through the engine, decided by
  the ``batched`` backend (and by ``clarabel`` on fewer epochs, for its cost
  per pair; ``--clarabel-epochs 0`` skips it);
* (c) ``theta`` as a third interval dimension (numpy branch and prune);
* (c') the plugin's search: the heading decided per box by the arcs' sweep
  (``localization/heading_search.py``);
* (d) 12 and 36 heading sectors, each a heading-free search.

(b), (c) and (d) (``benchmarks/heading_options.py``) use the budget (c')
chose at each epoch, so that they box the same set; (a) and (c') choose
their own (the heading-free model's bands are other bands).  Columns: the
epochs boxed, how many boxes hold the truth (and the true heading: (c')
only), the median and largest box, CPU ms per epoch, (box, range) pair tests
per epoch and CPU us per pair.

``--full`` also runs the whole ``locate`` (tube, estimates, smoother) on the
first ``--full-epochs`` range times (default: all 3526) heading-free and with
the heading boxes (``localization/heading.py`` in place of ``search_epoch``,
the one call site; patched here, the lead wires it), at ``--window`` and at
5 s.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import heading_options as options
import numpy as np
from numpy.typing import NDArray

import sosbox_range.localization.locate as locate_module
from sosbox.plugin_api import Settings
from sosbox_range.io.odometry import read_odometry
from sosbox_range.io.range_log import read_range_log
from sosbox_range.io.true_path import read_true_path
from sosbox_range.localization.anchors import anchors_from_file
from sosbox_range.localization.epoch_search import search_epoch
from sosbox_range.localization.epochs import epoch_times, epochs_of
from sosbox_range.localization.evaluation import evaluate
from sosbox_range.localization.heading import as_epoch_box, heading_boxes, heading_model
from sosbox_range.localization.heading_search import HeadingEpoch, heading_epochs_of, heading_search
from sosbox_range.localization.motion import OdometryBound
from sosbox_range.models.range_models import BoundedError

FloatArray = NDArray[np.float64]
PLAZA1 = Path(__file__).resolve().parents[1] / "plugins/sosbox-range/src/sosbox_range/data/plaza1"
SCALE = (0.934, 0.934)
E = 1.0
MIN_SIZE = 0.1
#: The boxes a Clarabel search of the pose family may evaluate (its cost per pair only).
CLARABEL_BOXES = 3000


@dataclass
class Row:
    """One option's figures."""

    name: str
    boxes: list[tuple[FloatArray | None, FloatArray | None]]
    truth: FloatArray
    cpu: float
    pairs: int
    heading_inside: int | None = None

    def line(self) -> str:
        areas = [float(np.prod(h - lo)) for lo, h in self.boxes if lo is not None and h is not None]
        inside = sum(
            lo is not None and h is not None and bool(np.all((lo <= p) & (p <= h)))
            for (lo, h), p in zip(self.boxes, self.truth, strict=True)
        )
        n = len(self.boxes)
        heading = "" if self.heading_inside is None else f"{self.heading_inside}"
        per_pair = 1e6 * self.cpu / self.pairs if self.pairs else float("nan")
        return (
            f"| {self.name} | {n} | {inside} | {heading} | {np.median(areas):.2f} | "
            f"{max(areas):.1f} | {1000 * self.cpu / n:.1f} | {self.pairs / n:.0f} | "
            f"{per_pair:.2f} |"
        )


def _timed(run: Callable[[], Any]) -> tuple[Any, float]:
    started = time.process_time()
    out = run()
    return out, time.process_time() - started


def _arrays(lo: Any, hi: Any) -> tuple[FloatArray | None, FloatArray | None]:
    if lo is None or hi is None:
        return None, None
    return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)


def _in_arc(arc: tuple[float, float] | None, theta: float) -> bool:
    if arc is None:
        return False
    return bool((theta - arc[0]) % (2 * np.pi) <= arc[1] - arc[0] + 1e-12)


def option_table(data: dict[str, Any], n: int, pose_n: int, clarabel_n: int, window: float) -> None:
    t_all = epoch_times(data["log"].t, None)
    at = t_all[np.linspace(0, t_all.size - 1, n).astype(int)]
    log, anchors, motion, truth = data["log"], data["anchors"], data["motion"], data["truth"]
    true_at = truth.at(at)
    heading_at = np.interp(at, truth.t, np.unwrap(truth.heading))
    model = heading_model(motion)
    assert model is not None
    free_epochs = epochs_of(log.t, log.beacon_ids, log.ranges, anchors, motion, window, at, SCALE)
    heps: list[HeadingEpoch] = heading_epochs_of(
        log.t, log.beacon_ids, log.ranges, anchors, model, E, window, at, SCALE
    )
    rows = []
    settings = Settings(min_size=MIN_SIZE)
    free, cpu = _timed(
        lambda: [search_epoch(e, BoundedError(E), settings, 1.0) for e in free_epochs]
    )
    rows.append(
        Row(
            "(a) heading-free (engine, separable)",
            [_arrays(b.lo, b.hi) for b in free],
            true_at,
            cpu,
            0,
        )
    )
    chosen, cpu = _timed(lambda: [heading_search(e, MIN_SIZE, 1.0) for e in heps])
    tolerated = [b.tolerated for b in chosen]
    pairs = sum(b.boxes * b.n_ranges for b in chosen)
    inside = sum(_in_arc(b.heading, th) for b, th in zip(chosen, heading_at, strict=True))
    rows.append(
        Row(
            "(c') heading by the arcs' sweep",
            [_arrays(b.lo, b.hi) for b in chosen],
            true_at,
            cpu,
            pairs,
            inside,
        )
    )
    got, cpu = _timed(
        lambda: [options.theta_boxes(e, b, MIN_SIZE) for e, b in zip(heps, tolerated, strict=True)]
    )
    rows.append(
        Row(
            "(c) theta as an interval axis",
            [(lo, hi) for lo, hi, _ in got],
            true_at,
            cpu,
            sum(p for *_, p in got),
        )
    )
    for count in (12, 36):
        got, cpu = _timed(
            lambda c=count: [
                options.sectors(e, b, c, MIN_SIZE) for e, b in zip(heps, tolerated, strict=True)
            ]
        )
        rows.append(
            Row(
                f"(d) {count} sectors (engine each)",
                [(lo, hi) for lo, hi, _ in got],
                true_at,
                cpu,
                0,
            )
        )
    pick = np.linspace(0, n - 1, pose_n).astype(int) if pose_n else np.array([], dtype=int)
    for backend, count in (("batched", pose_n), ("clarabel", clarabel_n)):
        if count == 0:
            continue
        which = pick[np.linspace(0, pick.size - 1, count).astype(int)]
        extra = {"max_boxes": CLARABEL_BOXES} if backend == "clarabel" else {}
        got, cpu = _timed(
            lambda w=which, be=backend, x=extra: [
                options.pose_family(heps[k], tolerated[k], MIN_SIZE, be, **x) for k in w
            ]
        )
        tests = sum(s["tests"] for *_, s in got)
        stopped = sum(s["stop"] != "exhausted" for *_, s in got)
        stop = f" ({stopped} stopped at {CLARABEL_BOXES} boxes)" if stopped else ""
        name = f"(b) pose family, {backend}{stop}"
        rows.append(Row(name, [(lo, hi) for lo, hi, _ in got], true_at[which], cpu, tests))
        same = [_arrays(chosen[k].lo, chosen[k].hi) for k in which]
        cpu = sum(chosen[k].cpu for k in which)
        pairs = sum(chosen[k].boxes * chosen[k].n_ranges for k in which)
        rows.append(Row("(c') on the same epochs", same, true_at[which], cpu, pairs))
        solves = sum(s["solves"] for *_, s in got)
        print(f"{name}: {solves} solves, {1e6 * cpu / max(solves, 1):.1f} us CPU per solve")
    print(
        f"\nPlaza1, {n} epochs spread over the run, window {window:g} s, E = {E:g}, scale 0.934\n"
    )
    print(
        "| option | epochs | truth inside | heading inside | median m^2 | max m^2 "
        "| CPU ms/epoch | pairs/epoch | us/pair |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(row.line())


def full_run(data: dict[str, Any], count: int | None, windows: tuple[float, ...]) -> None:
    log, anchors, motion, truth = data["log"], data["anchors"], data["motion"], data["truth"]
    at = epoch_times(log.t, None)
    at = at if count is None else at[:count]
    print(f"\nlocate on the first {at.size} range times (tube, estimates, smoother)\n")
    print("| run | window | inside | median m^2 | max m^2 | ATE m | CPU ms/epoch |")
    print("|---|---|---|---|---|---|---|")
    for window in windows:
        opts = locate_module.LocateOptions(
            model=BoundedError(E),
            settings=Settings(min_size=MIN_SIZE),
            window=window,
            scale=SCALE,
            at=at,
        )
        for heading in (False, True):
            original = locate_module.search_epoch
            started = time.process_time()
            if heading:
                model = heading_model(motion)
                assert model is not None
                boxes = heading_boxes(
                    log.t,
                    log.beacon_ids,
                    log.ranges,
                    anchors,
                    model,
                    E,
                    window,
                    at,
                    SCALE,
                    MIN_SIZE,
                    1.0,
                )
                by_time = {b.t: as_epoch_box(b) for b in boxes}
                locate_module.search_epoch = lambda e, *_, b=by_time: b[e.t]  # type: ignore[assignment]
            try:
                result = locate_module.locate(
                    log.t, log.beacon_ids, log.ranges, anchors, motion, opts
                )
            finally:
                locate_module.search_epoch = original  # type: ignore[assignment]
            cpu = time.process_time() - started
            epochs = epochs_of(
                log.t, log.beacon_ids, log.ranges, anchors, motion, window, at, SCALE
            )
            _, s = evaluate(epochs, result.epochs, truth.at(at), BoundedError(E))
            name = "heading (c')" if heading else "heading-free"
            print(
                f"| {name} | {window:g} s | {s['contained']} of {s['epochs']} | "
                f"{s['median_area']:.2f} | {s['max_area']:.1f} | {s['ate']:.3f} | "
                f"{1000 * cpu / at.size:.1f} |"
            )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--epochs", type=int, default=200)
    p.add_argument("--pose-epochs", type=int, default=10)
    p.add_argument("--clarabel-epochs", type=int, default=1)
    p.add_argument("--window", type=float, default=3.0)
    p.add_argument("--full", action="store_true")
    p.add_argument("--full-epochs", type=int, default=None)
    args = p.parse_args()
    log = read_range_log(PLAZA1 / "ranges.csv")
    odometry = read_odometry(PLAZA1 / "odometry.csv")
    data = {
        "log": log,
        "anchors": anchors_from_file(PLAZA1 / "beacons.csv")[0],
        "motion": OdometryBound(odometry),
        "truth": read_true_path(PLAZA1 / "trajectory.csv"),
    }
    option_table(data, args.epochs, args.pose_epochs, args.clarabel_epochs, args.window)
    if args.full:
        full_run(data, args.full_epochs, (args.window, 5.0))


if __name__ == "__main__":
    main()
