"""Facts for the heading model's odometry bound, measured against true paths.

The model (``localization/relative_odometry.py``): at an epoch ``t0`` with
the unknown heading ``theta``, ``x(t) = x(t0) + R(theta) Delta(t0, t) + e``
with ``|e| <= a L + b + L (k T + w |t - t0|)`` (defaults ``a = 0.1``, ``b =
0.2`` m, ``k = 0.1`` per radian turned, ``w = 0.01`` rad/s).  Per data set
and window ``W`` (1, 2, 3, 5 s), at every odometry time ``t0``:

* ``viol``: the fraction of epochs at which no heading satisfies the bound
  for every odometry time ``t`` of ``[t0 - W, t0 + W]`` (headings every
  0.25 degrees: an upper bound on the fraction);
* ``worst``: the largest excess ``|e| - bound`` at the best heading (m);
* ``|e|``: the median and 99th percentile of the error at the true
  heading (the path's, plus the odometry's constant mounting offset);
* the times of the 3 s windows' violations, grouped.

Usage::

    python benchmarks/heading_odometry_facts.py [M3500_DIR]

Measured (the defaults; ``viol``, ``worst``, ``|e|`` median / 99 %):

* Plaza1 (9657 epochs): 1 s 0.36 %, 0.49 m, 0.016 / 0.21 m; 2 s 0.78 %,
  0.80 m, 0.031 / 0.46 m; 3 s 1.35 %, 0.81 m, 0.044 / 0.87 m; 5 s 2.0 %,
  0.91 m, 0.066 / 1.08 m.  The 3 s violations fall in 7 groups (695-696,
  703-709, 728-733, 947-948, 1403-1413, 1648, 1924-1927 s after the start):
  sideways jumps of the true path of 0.3-1.1 m within one 0.2 s step (706,
  730, 948, 1406 s), a slide (695 s) and reversing (1403-1413, 1924-1927 s:
  the odometry's distances have no sign).  The heading-free bound holds at
  every epoch (``benchmarks/odometry_bound_facts.py``).
* M3500, the bundled excerpt (301 epochs) and the whole run (3500): no
  violation at any window; ``|e|`` 0.031 / 0.070 m (1 s) to 0.137 / 0.357 m
  (5 s) on the whole run.  The odometry's frame is the true heading turned
  by 180 degrees (its ``vx`` is negative): the unknown heading absorbs it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sosbox_range.io.measurements import plaza1
from sosbox_range.io.odometry import Odometry, read_odometry
from sosbox_range.io.true_path import TruePath, read_true_path
from sosbox_range.localization.motion import OdometryBound
from sosbox_range.localization.relative_odometry import RelativeOdometry

FloatArray = NDArray[np.float64]
EXCERPT = Path(__file__).parents[1] / "plugins/sosbox-range/tests/data/m3500_excerpt"
WINDOWS = (1.0, 2.0, 3.0, 5.0)
HEADINGS = np.radians(np.arange(0.0, 360.0, 0.25))


def _rotate(v: FloatArray, theta: FloatArray) -> FloatArray:
    """``R(theta) v`` for each heading (``(H,)``) and vector (``(k, 2)``): ``(H, k, 2)``."""
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], axis=2)


def _mounting(odo: Odometry, truth: TruePath, model: RelativeOdometry) -> float:
    """The constant offset between the true heading and the odometry's direction of motion."""
    t = odo.t[(odo.t > truth.span[0]) & (odo.t < truth.span[1])]
    moved = np.diff(truth.at(t), axis=0)
    step, _ = model.between(t[:-1], t[1:])
    ok = (np.linalg.norm(moved, axis=1) > 0.05) & (np.linalg.norm(step, axis=1) > 0.05)
    assert truth.heading is not None
    heading = np.interp(t[:-1], truth.t, np.unwrap(truth.heading))
    world = np.arctan2(moved[:, 1], moved[:, 0]) - np.arctan2(step[:, 1], step[:, 0])
    diff = world[ok] - heading[ok]
    return float(np.arctan2(np.median(np.sin(diff)), np.median(np.cos(diff))))


def facts(name: str, odo: Odometry, truth: TruePath) -> None:
    model = RelativeOdometry(OdometryBound(odo))
    assert truth.heading is not None
    offset = _mounting(odo, truth, model)
    print(f"\n== {name}: heading model {model.describe()}")
    print(f"   mounting offset (true heading to odometry frame): {np.degrees(offset):.1f} deg")
    print(" window  epochs   viol    worst_m  |e| median  |e| 99%   e/bound median")
    lo, hi = max(odo.span[0], truth.span[0]), min(odo.span[1], truth.span[1])
    t_all = odo.t[(odo.t >= lo) & (odo.t <= hi)]
    where = truth.at(t_all)
    true_heading = np.interp(t_all, truth.t, np.unwrap(truth.heading)) + offset
    events: list[float] = []
    for w in WINDOWS:
        bad, worst, errors, ratios = 0, 0.0, [], []
        for k, t0 in enumerate(t_all):
            a, b = np.searchsorted(t_all, [t0 - w, t0 + w + 1e-9])
            delta, bound = model.displacement(float(t0), t_all[a:b])
            moved = where[a:b] - where[k]
            at_truth = moved - _rotate(delta, true_heading[k : k + 1])[0]
            e = np.linalg.norm(at_truth, axis=1)
            errors.append(e.max())
            ratios.append(float(np.max(e / bound)))
            if np.all(e <= bound):
                continue
            excess = np.linalg.norm(moved[None] - _rotate(delta, HEADINGS), axis=2) - bound
            best = float(excess.max(axis=1).min())
            if best > 0:
                bad += 1
                worst = max(worst, best)
                if w == 3.0:
                    events.append(float(t0 - t_all[0]))
        q = np.quantile(errors, [0.5, 0.99])
        print(
            f"{w:6.0f}  {t_all.size:6d}  {bad / t_all.size:6.4f}  {worst:8.3f}  {q[0]:10.3f}  "
            f"{q[1]:8.3f}  {np.median(ratios):14.2f}"
        )
    groups: list[list[float]] = []
    for t in events:
        if groups and t - groups[-1][1] <= 3.0:
            groups[-1][1] = t
        else:
            groups.append([t, t])
    shown = ", ".join(f"{a:.0f}-{b:.0f}" if b - a >= 1 else f"{a:.0f}" for a, b in groups)
    print(f"   3 s windows violating, s after the start ({len(groups)} groups): {shown or 'none'}")


def main(argv: list[str]) -> None:
    plaza = plaza1().ranges.parent
    facts("Plaza1", read_odometry(plaza / "odometry.csv"), read_true_path(plaza / "trajectory.csv"))
    excerpt = EXCERPT / "M3500_heavy-tailed_Input_excerpt.txt"
    facts("M3500 excerpt", read_odometry(excerpt), read_true_path(EXCERPT / "M3500_GT_excerpt.txt"))
    if argv:
        root = Path(argv[0])
        full = root / "M3500_heavy-tailed_Input.txt"
        facts("M3500 full", read_odometry(full), read_true_path(root / "M3500_GT.txt"))


if __name__ == "__main__":
    main(sys.argv[1:])
