"""Facts for localization's motion and range error models, measured with the new readers.

1. How often the heading-free odometry bound ``|x(t1) - x(t0)| <= travelled(t0, t1)``
   holds on Plaza1, the bundled M3500 excerpt and the full M3500 ground truth,
   for windows of 1, 2, 5 and 10 s (a window starts at every odometry time).
2. Which time an M3500 ``odom2`` line describes (the step before or after it).
3. M3500's pseudoranges: modules per time stamp, ``range - true distance``
   quantiles, and whether an epoch (one time stamp) shares a common offset.

Usage::

    python benchmarks/odometry_bound_facts.py [PLAZA1_DIR] [M3500_DIR]

Defaults: the bundled Plaza1 directory (its ``odometry.csv`` must be there or
in PLAZA1_DIR) and no full M3500 (the bundled excerpt only).

Measured (linear inside a step; fraction of windows violating, worst excess):

* Plaza1, 9606-9651 windows: no violation at 1, 2, 5 or 10 s (its step
  distances equal the true step lengths to 0.06 %: 1491 of 9656 single
  0.2 s steps fall short, by at most 0.13 mm).
* M3500 full (excerpt): 1 s 49.5 % (48.7 %), worst 0.080 m = 8.8 % of the
  distance travelled; 2 s 38.0 % (41.1 %), 0.105 m, 5.6 %/m; 5 s 2.8 %
  (4.1 %), 0.200 m, 4.2 %/m; 10 s 0.03 % (0), 0.013 m, 0.1 %/m.
* M3500 range2, 7-8 distinct modules per epoch; per-epoch median residual
  robust std 0.27 m vs 0.26 m expected from within-epoch noise alone (heavy-tailed):
  no common per-epoch offset.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sosbox_range.io.measurements import plaza1
from sosbox_range.io.odometry import Odometry, read_odometry
from sosbox_range.io.range_log import read_range_log
from sosbox_range.io.true_path import TruePath, read_true_path

FloatArray = NDArray[np.float64]
EXCERPT = Path(__file__).parents[1] / "plugins/sosbox-range/tests/data/m3500_excerpt"
WINDOWS = (1.0, 2.0, 5.0, 10.0)


def bound_facts(name: str, odo: Odometry, truth: TruePath) -> None:
    """Print, per window, the violations of the heading-free bound (linear and whole steps)."""
    print(f"\n== {name}: odometry bound |x(t1) - x(t0)| <= travelled(t0, t1)")
    print(" window  n_windows  viol_lin  worst_lin_m  worst_lin/m  viol_whole  worst_whole_m")
    lo = max(odo.span[0], truth.span[0])
    hi = min(odo.span[1], truth.span[1])
    for w in WINDOWS:
        t0 = odo.t[(odo.t >= lo) & (odo.t + w <= hi)]
        t1 = t0 + w
        moved = np.linalg.norm(truth.at(t1) - truth.at(t0), axis=1)
        row = [f"{w:6.0f}  {t0.size:9d}"]
        for whole in (False, True):
            bound = odo.travelled_between(t0, t1, whole_steps=whole)
            excess = moved - bound
            viol = excess > 0
            worst = float(excess.max()) if excess.size else float("nan")
            per_m = float(np.max(excess[viol] / np.maximum(bound[viol], 1e-9))) if viol.any() else 0
            row.append(f"{viol.mean():9.4f}  {max(worst, 0):11.3f}")
            if not whole:
                row.append(f"{per_m:11.3f}")
        print("  ".join(row))


def _wrap(a: FloatArray) -> FloatArray:
    return np.asarray((a + np.pi) % (2 * np.pi) - np.pi, dtype=np.float64)


def odom2_convention(input_path: Path, gt_path: Path) -> None:
    """Compare each odom2 line with the true step before and after its time."""
    rows = [ln.split() for ln in input_path.read_text().splitlines() if ln.startswith("odom2")]
    od = np.array([[float(v) for v in r[1:5]] for r in rows])  # t vx vy w
    truth = read_true_path(gt_path)
    assert truth.heading is not None
    k = od[:, 0].astype(int)  # M3500: pose k at t = k
    assert np.array_equal(truth.t, np.arange(len(truth)))
    keep = (k >= 1) & (k + 1 < len(truth))
    k, od = k[keep], od[keep]
    th, p = truth.heading, truth.xy

    def body(step: FloatArray, theta: FloatArray) -> FloatArray:
        c, s = np.cos(theta), np.sin(theta)
        return np.column_stack([c * step[:, 0] + s * step[:, 1], -s * step[:, 0] + c * step[:, 1]])

    before, after = p[k] - p[k - 1], p[k + 1] - p[k]
    v = od[:, 1:3]
    print(f"\n== odom2 at t = k vs the true motion ({len(k)} lines, {gt_path.name})")
    cases = {
        "turn rate vs heading(k) - heading(k-1)": np.abs(_wrap(od[:, 3] - (th[k] - th[k - 1]))),
        "turn rate vs heading(k+1) - heading(k)": np.abs(_wrap(od[:, 3] - (th[k + 1] - th[k]))),
        "v vs p(k)-p(k-1) in frame k-1": np.linalg.norm(v - body(before, th[k - 1]), axis=1),
        "v vs p(k)-p(k-1) in frame k": np.linalg.norm(v - body(before, th[k]), axis=1),
        "v vs p(k+1)-p(k) in frame k": np.linalg.norm(v - body(after, th[k]), axis=1),
    }
    for label, err in cases.items():
        print(
            f"  {label:42s} median {np.median(err):.3f}  90% {np.quantile(err, 0.9):.3f}  "
            f"within 0.3: {np.mean(err < 0.3):.4f}"
        )


def range_facts(input_path: Path, gt_path: Path) -> None:
    """Modules per epoch and ``range - distance`` statistics, with a per-epoch offset test."""
    log = read_range_log(input_path)
    truth = read_true_path(gt_path)
    assert log.beacon_positions is not None
    b = np.array([log.beacon_positions[i] for i in log.beacon_ids])
    inside = truth.covers(log.t)
    d = np.linalg.norm(truth.at(log.t[inside]) - b[inside], axis=1)
    res = log.ranges[inside] - d
    t = log.t[inside]
    epochs, index, per = np.unique(t, return_inverse=True, return_counts=True)
    ids = np.asarray(log.beacon_ids, dtype=object)[inside]
    distinct = np.array([len(set(ids[index == e])) for e in range(len(epochs))])
    print(
        f"\n== {input_path.name}: {len(log)} ranges kept, {log.dropped_negative} negative dropped"
    )
    print(
        f"  epochs {len(epochs)}, ranges per epoch min {per.min()} max {per.max()}, "
        f"distinct modules per epoch min {distinct.min()} median {np.median(distinct):.0f} "
        f"max {distinct.max()}"
    )
    a = np.abs(res)
    q = np.quantile(a, [0.5, 0.9, 0.99])
    print(
        f"  |range - distance|: median {q[0]:.3f}  90% {q[1]:.3f}  99% {q[2]:.3f}  "
        f"max {a.max():.3f} m;  signed median {np.median(res):.3f}, mean {res.mean():.3f}"
    )
    sq = np.quantile(res, [0.01, 0.05, 0.5, 0.95, 0.99])
    print("  signed quantiles 1/5/50/95/99 %: " + " ".join(f"{v:.3f}" for v in sq))
    med = np.array([np.median(res[index == e]) for e in range(len(epochs))])
    within = res - med[index]
    mad = 1.4826 * np.median(np.abs(within))
    spread = 1.4826 * np.median(np.abs(med - np.median(med)))
    print(
        f"  per-epoch median of the residual: robust std {spread:.3f} m "
        f"(IQR {np.subtract(*np.quantile(med, [0.75, 0.25])):.3f}); "
        f"within-epoch robust std after removing it {mad:.3f} m; "
        f"overall robust std {1.4826 * np.median(np.abs(res - np.median(res))):.3f} m"
    )
    # A common offset would make the median of n iid residuals vary like sigma*1.25/sqrt(n):
    n = float(np.median(per))
    print(
        f"  expected spread of an epoch median without a common offset "
        f"(~1.2533 * {mad:.3f} / sqrt({n:.0f})): {1.2533 * mad / np.sqrt(n):.3f} m"
    )


def main(argv: list[str]) -> None:
    plaza = Path(argv[0]) if argv else plaza1().ranges.parent
    odo_path = plaza / "odometry.csv"
    if odo_path.is_file():
        bound_facts("Plaza1", read_odometry(odo_path), read_true_path(plaza / "trajectory.csv"))
    else:
        print(f"no {odo_path}: Plaza1 skipped (give the directory holding odometry.csv)")
    excerpt_in = EXCERPT / "M3500_heavy-tailed_Input_excerpt.txt"
    excerpt_gt = EXCERPT / "M3500_GT_excerpt.txt"
    bound_facts("M3500 excerpt", read_odometry(excerpt_in), read_true_path(excerpt_gt))
    odom2_convention(excerpt_in, excerpt_gt)
    range_facts(excerpt_in, excerpt_gt)
    if len(argv) > 1:
        root = Path(argv[1])
        gt = root / "M3500_GT.txt"
        full = root / "M3500_heavy-tailed_Input.txt"
        bound_facts("M3500 full", read_odometry(full), read_true_path(gt))
        odom2_convention(full, gt)
        for kind in ("heavy-tailed", "multimodal", "skewed"):
            range_facts(root / f"M3500_{kind}_Input.txt", gt)


if __name__ == "__main__":
    main(sys.argv[1:])
