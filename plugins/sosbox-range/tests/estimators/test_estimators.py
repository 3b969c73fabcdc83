"""The estimator registry: baselines have their own result type and refuse bad options."""

from __future__ import annotations

import numpy as np
import pytest
import synthetic

from sosbox.errors import ConfigError
from sosbox_range import BeaconData, MapOptions, Measurements, map_beacon, map_beacons
from sosbox_range.estimators.registry import ESTIMATORS, EstimateResult, Start, get_estimator
from sosbox_range.mapping.options import METHODS

TRUTH = np.array([2.3, -1.7])


def _beacon() -> BeaconData:
    pos = synthetic.circle(24)
    return BeaconData("b", pos, synthetic.ranges(pos, TRUTH))


def test_registry_is_the_methods_but_sosbox() -> None:
    assert ("sosbox", *ESTIMATORS) == METHODS
    assert set(ESTIMATORS) == {"trilat", "lm", "occgrid", "robust-lm"}
    assert [e.name for e in ESTIMATORS.values() if e.refines] == ["robust-lm"]
    with pytest.raises(ConfigError, match="unknown estimator 'nope'"):
        get_estimator("nope")


@pytest.mark.parametrize("method", list(ESTIMATORS))
def test_a_baseline_result_is_an_estimate_not_a_search(method: str) -> None:
    res = map_beacon(_beacon(), MapOptions(method=method), truth=TRUTH)
    assert isinstance(res, EstimateResult)
    assert not hasattr(res, "search") and not hasattr(res, "clusters")
    assert res.method == method and res.status == "ok"
    assert res.estimate == res.point and res.error is not None and res.error < 0.5


@pytest.mark.parametrize(
    ("method", "options", "message"),
    [
        ("trilat", {"cell": 1.0}, "method 'trilat': unknown option 'cell'; valid options: none"),
        ("occgrid", {"cell": 0}, "option 'cell' must be a finite number > 0, got 0"),
        ("occgrid", {"cell": float("nan")}, "option 'cell' must be a finite number > 0"),
        ("occgrid", {"max_pairs": 0}, "option 'max_pairs' must be a positive integer"),
        ("occgrid", {"seed": -1}, "option 'seed' must be an integer >= 0"),
        ("occgrid", {"min_baseline": -1.0}, "option 'min_baseline' must be a finite number >= 0"),
        ("lm", {"max_nfev": 2.5}, "option 'max_nfev' must be a positive integer"),
        ("lm", {"x0": "here"}, "option 'x0' must be a point"),
        ("robust-lm", {"loss": "l2"}, "option 'loss' must be one of soft_l1, huber"),
        ("robust-lm", {"f_scale": 0.0}, "option 'f_scale' must be a finite number > 0"),
    ],
)
def test_bad_options_are_config_errors(method: str, options: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        MapOptions(method=method, method_options=options)


def test_a_point_of_the_wrong_dimension_is_refused_before_estimating() -> None:
    data = Measurements("x", 2, (_beacon(),))
    with pytest.raises(ConfigError, match="option 'x0' must have 2 coordinates"):
        map_beacons(data, method="robust-lm", method_options={"x0": [0.0, 0.0, 0.0]})


def test_data_a_method_cannot_use_is_an_empty_result() -> None:
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    res = get_estimator("occgrid").estimate(BeaconData("c", pos, np.full(3, 0.1)))
    assert res.status == "empty" and res.point is None and "no pair" in res.message


def test_a_refining_estimator_starts_where_it_is_told() -> None:
    robust = get_estimator("robust-lm")
    start = Start(tuple(TRUTH + 0.5), {"start": "mine"}, outliers_tolerated=3, elapsed=1.0)
    res = robust.estimate(_beacon(), {}, TRUTH, start)
    assert res.details["start"] == "mine" and res.details["x0"] == list(TRUTH + 0.5)
    assert res.outliers_tolerated == 3 and res.elapsed >= 1.0
    assert res.error is not None and res.error < 1e-6
    with pytest.raises(ConfigError, match="needs a start point"):
        robust.estimate(_beacon())
