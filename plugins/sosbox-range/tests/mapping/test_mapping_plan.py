"""The checked plan: built once, checked once, run as it is."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import synthetic

from sosbox.errors import ConfigError, DataError
from sosbox_range import BeaconData, MapOptions, Measurements, map_beacons
from sosbox_range.mapping.batch import run_plan
from sosbox_range.mapping.plan import plan_mapping
from sosbox_range.mapping.status import BeaconStatus

BEACONS = np.array([[3.0, -2.0], [-5.0, 4.0]])


def _data() -> Measurements:
    pos = synthetic.circle()
    beacons = tuple(
        BeaconData(str(k), pos, synthetic.ranges(pos, b)) for k, b in enumerate(BEACONS)
    )
    return Measurements("synthetic", 2, beacons)


def test_map_beacons_is_the_plan_run() -> None:
    data, options = _data(), MapOptions.create(min_size=0.05)
    truth = {str(k): b for k, b in enumerate(BEACONS)}
    direct = map_beacons(data, options, truth=truth)
    planned = run_plan(plan_mapping(data, options, truth))
    assert [b.box for b in direct.beacons] == [b.box for b in planned.beacons]
    assert [b.status for b in planned.beacons] == [BeaconStatus.OK, BeaconStatus.OK]


def test_a_plan_of_some_beacons_keeps_their_order_and_truth() -> None:
    truth = {"0": (3.0, -2.0), "1": (-5.0, 4.0)}
    plan = plan_mapping(_data(), MapOptions(), truth, beacons=["1", "0"]).only(["0"])
    assert list(plan.data.ids) == ["0"] and dict(plan.truths) == {"0": (3.0, -2.0)}


def test_the_plan_refuses_bad_input_before_any_search() -> None:
    data = _data()
    with pytest.raises(ConfigError, match=r"^--box: 6 numbers given but synthetic is 2D"):
        plan_mapping(data, MapOptions(box=((0, 0, 0), (1, 1, 1))), labels={"box": "--box"})
    with pytest.raises(ConfigError, match="--backend: unknown backend"):
        plan_mapping(data, MapOptions.create(backend="nosuch"), labels={"backend": "--backend"})
    with pytest.raises(DataError, match="truth: no position for beacon '1'"):
        plan_mapping(data, truth={"0": (0.0, 0.0)})


def test_statuses_are_their_strings() -> None:
    assert BeaconStatus.DEAD_END == "dead_end" and f"{BeaconStatus.OK}" == "ok"


def test_the_route_tracer_counts_stays_and_returns() -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "benchmarks"))
    try:
        from trace_map_route import figures
    finally:
        sys.path.pop(0)
    route = ["a:f", "a:g", "b:h", "a:i", "c:j", "b:k"]
    assert figures(route) == (5, 3, 2)
