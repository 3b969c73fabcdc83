"""``sosbox calibrate`` robust to a bad surveyed beacon, and the baselines with the scale fit.

    python benchmarks/bench_calibrate_robust.py

1. Plaza1, leave one out: calibrate on the other three beacons (``E = 1``),
   ``--outliers 0.08`` and ``--outliers auto`` (K = 1): the interval, its
   width, the beacons dropped, and whether it holds the left-out beacon's
   least-squares scale ``s_ls = sum d r / sum r^2``.
2. Synthetic (seeded), five surveyed beacons read with scale 0.934, noise
   within +-0.9 E (E = 0.3), 4 % gross outliers on three and 25 % on two:
   leave one out, ``--outliers 0.08``, every beacon must agree (the old
   behaviour) and the consensus (now): the interval or the error, and the
   beacons dropped.
3. Plaza1, the baselines (trilat, lm, occgrid, robust-lm started from
   Trilat's scaled estimate) without the scale, with ``--model scale``
   (s in [0.8, 1.2]) and with the leave-one-out calibration's interval: the
   error to the surveyed beacon (metres) and the fitted s.

Exit status 0 (figures only).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "plugins/sosbox-range/tests/support"))

import synthetic

from sosbox.plugin_api import DataError
from sosbox_range.estimators.registry import ESTIMATORS, Start, get_estimator
from sosbox_range.io.measurements import Measurements, load_measurements, load_truth, plaza1
from sosbox_range.mapping.calibration import Calibration, calibrate
from sosbox_range.models.range_models import ScaledRange

TRUE_SCALE = 0.934


def _s_ls(data: Measurements, truth: dict[str, tuple[float, ...]], beacon: str) -> float:
    b = data.beacon(beacon)
    d = synthetic.ranges(b.positions, np.asarray(truth[beacon]))
    return float(np.sum(d * b.ranges) / np.sum(b.ranges**2))


def _row(cal: Calibration) -> str:
    dropped = ",".join(d.id for d in cal.dropped) or "-"
    return f"[{cal.lo:.5f}, {cal.hi:.5f}] width {cal.width:.5f} dropped {dropped}"


def plaza_leave_one_out() -> dict[str, Calibration]:
    ds = plaza1()
    data, truth = load_measurements(ds.ranges), load_truth(ds.beacons)
    print("1. Plaza1 leave-one-out calibration (E = 1)")
    cals = {}
    for label, kwargs in (("0.08", {"outlier_fraction": 0.08}), ("auto", {"auto_outliers": 1.0})):
        for left in data.ids:
            others = [b for b in data.ids if b != left]
            t0 = time.process_time()
            cal = calibrate(data, truth, 1.0, beacons=others, **kwargs)  # type: ignore[arg-type]
            cpu = time.process_time() - t0
            s = _s_ls(data, truth, left)
            holds = "holds" if cal.lo <= s <= cal.hi else "MISSES"
            print(f"  --outliers {label:4} without {left}: {_row(cal)}; s_ls {s:.5f} {holds}; "
                  f"{cpu:.2f} s CPU")  # fmt: skip
            if label == "auto":
                cals[left] = cal
    return cals


def synthetic_two_bad() -> None:
    beacons = {
        "A": np.array([3.137, -2.281]),
        "B": np.array([-6.412, 4.873]),
        "C": np.array([7.5, 6.2]),
        "D": np.array([-4.0, -7.3]),
        "E": np.array([0.6, 9.1]),
    }
    bad, e = ("B", "D"), 0.3
    rng = np.random.default_rng(7)
    pos = np.concatenate([synthetic.circle(100), synthetic.lawnmower(100)])
    ranges = {}
    for b, x in beacons.items():
        d = synthetic.ranges(pos, x)
        r = (d + rng.uniform(-0.9 * e, 0.9 * e, d.shape)) / TRUE_SCALE
        wrong = rng.choice(d.size, int((0.25 if b in bad else 0.04) * d.size), replace=False)
        r[wrong] = rng.uniform(0.0, 40.0, wrong.size)
        ranges[b] = r
    with tempfile.TemporaryDirectory() as tmp:
        path = synthetic.write_measurements(Path(tmp) / "r.csv", pos, beacons, ranges)
        data = load_measurements(path)
    truth = {b: tuple(x.tolist()) for b, x in beacons.items()}
    print(f"2. Synthetic, 25 % outliers on beacons {', '.join(bad)}, --outliers 0.08, E = {e}")
    for left in beacons:
        others = [b for b in beacons if b != left]
        for robust in (False, True):
            try:
                cal = calibrate(data, truth, e, 0.08, beacons=others, robust=robust)
                inside = "holds" if cal.lo <= TRUE_SCALE <= cal.hi else "MISSES"
                shown = f"{_row(cal)}; {TRUE_SCALE} {inside}"
            except DataError as exc:
                shown = f"error: {str(exc)[:90]}..."
            mode = "consensus " if robust else "all agree "
            print(f"  without {left}, {mode}: {shown}")


def baselines(cals: dict[str, Calibration]) -> None:
    ds = plaza1()
    data, truth = load_measurements(ds.ranges), load_truth(ds.beacons)
    print("3. Plaza1 baselines: error to the surveyed beacon in m (fitted s)")
    for method in ESTIMATORS:
        for label in ("no scale", "--model scale", "calibrated"):
            cells, t0 = [], time.process_time()
            for b in data.ids:
                model = None
                if label == "--model scale":
                    model = ScaledRange(1.0)
                elif label == "calibrated":
                    model = ScaledRange(1.0, (cals[b].lo, cals[b].hi))
                beacon = data.beacon(b)
                start = Start(get_estimator("trilat").estimate(beacon, model=model).point or ())
                res = get_estimator(method).estimate(
                    beacon, truth=truth[b], start=start, model=model
                )
                s = res.details.get("scale", {}).get("value")
                cells.append(f"{b}: {res.error:.2f}" + ("" if s is None else f" ({s:.4f})"))
            cpu = (time.process_time() - t0) / len(data.ids)
            print(f"  {method:9} {label:13} {'  '.join(cells)}  {cpu:.2f} s CPU/beacon")


def main() -> int:
    cals = plaza_leave_one_out()
    synthetic_two_bad()
    baselines(cals)
    return 0


if __name__ == "__main__":
    sys.exit(main())
