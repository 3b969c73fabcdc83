"""``locate`` end to end on synthetic data with a known path: containment, estimates, areas."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from locate_sets import BEACONS, odometry_of, path_at, range_log, walk

from sosbox_range.localization.anchors import anchors_from_file, anchors_from_points
from sosbox_range.localization.epochs import epochs_of
from sosbox_range.localization.evaluation import evaluate
from sosbox_range.localization.locate import LocateOptions, locate
from sosbox_range.localization.motion import MotionBound, OdometryBound, SpeedBound
from sosbox_range.models.range_models import BoundedError

SPEED = 1.0
WINDOW = 2.0
E = 0.2


def _scenario(seed: int, seconds: float = 12.0) -> tuple[np.ndarray, np.ndarray, tuple]:
    rng = np.random.default_rng(seed)
    times, positions = walk(rng, int(seconds / 0.5) + 1, 0.5, speed=SPEED, start=(-3.0, 2.0))
    return times, positions, range_log(rng, times, positions, 0.2)


def _options(**kw: object) -> LocateOptions:
    return LocateOptions(BoundedError(E), window=WINDOW, every=1.0, **kw)  # type: ignore[arg-type]


def _truth_at(times: np.ndarray, positions: np.ndarray, result_t: list[float]) -> np.ndarray:
    return path_at(times, positions, np.array(result_t))


@pytest.mark.parametrize("seed", [0, 1])
def test_noise_free_every_epoch_holds_the_truth(seed: int) -> None:
    times, positions, (t, ids, r) = _scenario(seed)
    result = locate(t, ids, r, anchors_from_points(BEACONS), SpeedBound(SPEED * 1.1), _options())
    truth = _truth_at(times, positions, [e.t for e in result.epochs])
    assert len(result.epochs) == 13
    for e, x in zip(result.epochs, truth, strict=True):
        assert e.contains(x), (e.t, e.lo, e.hi, x)
        assert e.own.lo is not None and e.own.hi is not None
        assert np.all(np.asarray(e.own.lo) <= x) and np.all(x <= np.asarray(e.own.hi))
        assert e.status != "contradicted"
        assert e.estimate is not None
        assert np.linalg.norm(np.subtract(e.estimate, x)) <= 1.0  # exact ranges: a close fit
    areas = [e.area or np.inf for e in result.epochs]
    errors = [
        np.linalg.norm(np.subtract(e.estimate, x))
        for e, x in zip(result.epochs, truth, strict=True)
    ]
    assert np.median(areas) <= 6.0 and max(areas) <= 40.0
    assert np.sqrt(np.mean(np.square(errors))) <= 0.4
    assert result.assumptions["error_bound"] == E and result.assumptions["window"] == WINDOW


def test_the_odometry_bound_holds_the_truth_too() -> None:
    times, positions, (t, ids, r) = _scenario(2)
    motion: MotionBound = OdometryBound(odometry_of(times, positions), 0.05, 0.05)
    result = locate(t, ids, r, anchors_from_points(BEACONS), motion, _options())
    truth = _truth_at(times, positions, [e.t for e in result.epochs])
    assert all(e.contains(x) for e, x in zip(result.epochs, truth, strict=True))
    speed = locate(t, ids, r, anchors_from_points(BEACONS), SpeedBound(SPEED * 1.1), _options())
    assert np.median([e.area for e in result.epochs]) < np.median([e.area for e in speed.epochs])


def test_with_gross_outliers_every_epoch_meeting_its_budget_holds_the_truth() -> None:
    times, positions, (t, ids, r) = _scenario(3, seconds=16)
    rng = np.random.default_rng(33)
    r = r.copy()
    bad = rng.choice(r.size, 6, replace=False)
    r[bad] += rng.choice([-1, 1], bad.size) * rng.uniform(5, 30, bad.size)
    r = np.abs(r)
    anchors, motion, options = anchors_from_points(BEACONS), SpeedBound(SPEED * 1.1), _options()
    result = locate(t, ids, r, anchors, motion, options)
    at = np.array([e.t for e in result.epochs])
    truth = path_at(times, positions, at)
    epochs = epochs_of(t, ids, r, anchors, motion, options.window, at, options.scale)
    scores, summary = evaluate(epochs, result.epochs, truth, options.model)
    met = [s.assumption_violated is False for s in scores]
    assert sum(met) >= 0.8 * len(met)  # the outliers are few: most epochs are covered
    for e, s, x, ok in zip(result.epochs, scores, truth, met, strict=True):
        assert s.truth_violations is not None
        if ok:
            assert e.own.lo is not None and e.own.hi is not None
            assert np.all(np.asarray(e.own.lo) <= x) and np.all(x <= np.asarray(e.own.hi)), e.t
    assert summary["missed_with_assumptions_met"] == 0
    assert max(s.truth_violations or 0 for s in scores) >= 1  # the outliers are in windows


def test_beacons_known_only_as_map_boxes_still_hold_the_truth(tmp_path: Path) -> None:
    times, positions, (t, ids, r) = _scenario(4)
    rng = np.random.default_rng(44)
    beacons = []
    for b, p in sorted(BEACONS.items()):
        below, above = rng.uniform(0.05, 0.6, 2), rng.uniform(0.05, 0.6, 2)  # off-centre boxes
        box = {"lo": list(np.subtract(p, below)), "hi": list(np.add(p, above))}
        beacons.append({"id": b, "status": "ok", "box": box})
    path = tmp_path / "map.json"
    path.write_text(json.dumps({"format": "sosbox-range-map", "beacons": beacons}))
    anchors, left_out = anchors_from_file(path)
    assert left_out == [] and all(a.radius > 0 for a in anchors.values())
    result = locate(t, ids, r, anchors, SpeedBound(SPEED * 1.1), _options())
    truth = _truth_at(times, positions, [e.t for e in result.epochs])
    assert all(e.contains(x) for e, x in zip(result.epochs, truth, strict=True))
    surveyed = locate(t, ids, r, anchors_from_points(BEACONS), SpeedBound(1.1), _options())
    assert np.median([e.area for e in result.epochs]) > np.median(
        [e.area for e in surveyed.epochs]
    )  # the beacons' uncertainty costs area


def test_an_unknown_scale_interval_holds_the_truth() -> None:
    times, positions, (t, ids, r) = _scenario(5, seconds=12)
    measured = r / 0.95  # the true distance is 0.95 times the range
    result = locate(
        t,
        ids,
        measured,
        anchors_from_points(BEACONS),
        SpeedBound(1.1),
        _options(scale=(0.93, 0.96)),
    )
    truth = _truth_at(times, positions, [e.t for e in result.epochs])
    assert all(e.contains(x) for e, x in zip(result.epochs, truth, strict=True))
    assert result.assumptions["scale_interval"] == [0.93, 0.96]
