"""``search_beacon_split``: one beacon's search split into subtrees is ``search_beacon``'s.

The expectation is :func:`search_beacon` on the same beacon and options:
the same box, clusters, status and counters, and the same paving leaf for
leaf, whether the subtrees run in this process or on two spawned workers
(the family travels by its registered name).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from sosbox_range import (
    BeaconResult,
    MapOptions,
    load_measurements,
    load_truth,
    plaza1,
    search_beacon,
    search_beacon_split,
)
from sosbox_range.io.measurements import BeaconData


@pytest.fixture(scope="module")
def beacon() -> tuple[BeaconData, tuple[float, ...]]:
    d = plaza1()
    data = load_measurements(d.ranges)
    first = data.beacons[0]
    return first, tuple(load_truth(d.beacons)[first.id])


@pytest.fixture(scope="module")
def pool() -> Iterator[ProcessPoolExecutor]:
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as executor:
        yield executor


def assert_same(split: BeaconResult, serial: BeaconResult) -> None:
    assert split.box == serial.box
    assert split.clusters == serial.clusters
    assert split.status == serial.status
    assert split.stats == serial.stats
    assert split.leaf_kinds == serial.leaf_kinds
    assert split.outliers_tolerated == serial.outliers_tolerated
    assert split.budget == serial.budget
    assert split.search is not None and serial.search is not None
    np.testing.assert_array_equal(split.search.leaves_lo, serial.search.leaves_lo)
    np.testing.assert_array_equal(split.search.leaves_hi, serial.search.leaves_hi)
    np.testing.assert_array_equal(split.search.leaf_outliers, serial.search.leaf_outliers)


OPTIONS = {
    "fixed budget": {"error_bound": 4.0, "outlier_fraction": 0.1, "min_size": 1e-4},
    "auto outliers": {"error_bound": 4.0, "auto_outliers": 2.0, "min_size": 1e-3},
}


@pytest.mark.parametrize("label", sorted(OPTIONS))
def test_a_split_beacon_search_is_search_beacon(
    label: str, beacon: tuple[BeaconData, tuple[float, ...]], pool: ProcessPoolExecutor
) -> None:
    data, truth = beacon
    opts = MapOptions.create(**OPTIONS[label])
    serial = search_beacon(data, opts, truth)
    assert serial.stats["levels"] > 8 and serial.leaves > 1000
    in_process = search_beacon_split(data, opts, truth, pieces=3)
    on_workers = search_beacon_split(data, opts, truth, pieces=2, executor=pool)
    assert_same(in_process, serial)
    assert_same(on_workers, serial)
    assert serial.box is not None
    if label == "auto outliers":  # two passes, each split
        assert serial.budget is not None and serial.budget["tolerated"] is not None
