"""``map_beacons`` and ``sosbox map`` on a Dask LocalCluster (2 worker processes).

Dask is in the ``dev`` extra, so CI runs these; without it they are skipped.
"""

from __future__ import annotations

import json
import multiprocessing
import warnings
from collections.abc import Iterator
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import pytest
from test_scale_out import GEN, OPTIONS, _data, _json, _with_bad_beacon

from sosbox_range import map_beacons
from sosbox_range.mapping.batch import BeaconError
from sosbox_range.mapping.results import MappingResult
from sosbox_range.parallel.executors import open_executor
from sosbox_range.parallel.workers import usable_cores

pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def dask_pool() -> Iterator[Executor]:
    with open_executor("dask", workers=2) as pool:
        assert pool is not None
        yield pool


@pytest.fixture(scope="module")
def serial() -> MappingResult:
    return map_beacons(_data(), **OPTIONS)


def test_a_local_cluster_gives_the_serial_result_and_records_an_error(
    dask_pool: Executor, serial: MappingResult
) -> None:
    res = map_beacons(_data(), executor=dask_pool, **OPTIONS)
    assert _json(res) == _json(serial)
    assert all(b.status == "ok" for b in res.beacons)
    bad = map_beacons(_with_bad_beacon(_data()), executor=dask_pool, **OPTIONS)
    assert bad.beacon("1").status == "error"
    assert "too large for double precision" in bad.beacon("1").message
    others = [b for b in _json(bad)["beacons"] if b["id"] != "1"]
    assert others == [b for b in _json(serial)["beacons"] if b["id"] != "1"]
    with pytest.raises(BeaconError, match=r"^beacon '1': family "):
        map_beacons(_with_bad_beacon(_data()), executor=dask_pool, fail_fast=True, **OPTIONS)


def _map_with_jobs_2() -> tuple[list[Any], list[str], bool]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = map_beacons(_data(), jobs=2, **OPTIONS)
    daemon = multiprocessing.current_process().daemon
    return [b.box for b in res.beacons], [str(w.message) for w in caught], daemon


def test_jobs_2_inside_a_dask_task_maps_there_with_a_warning(
    dask_pool: Executor, serial: MappingResult
) -> None:
    boxes, messages, daemon = dask_pool.submit(_map_with_jobs_2).result()
    assert daemon  # Dask's worker processes may not start processes of their own
    assert boxes == [b.box for b in serial.beacons]
    assert len(messages) == 1 and "daemonic process" in messages[0]


def test_sosbox_map_executor_dask_writes_the_json_of_jobs_1(tmp_path: Path) -> None:
    from sosbox.cli.main import main

    ranges, truth = GEN.write(GEN.generate(4, seed=3), tmp_path / "data")
    argv = ["map", str(ranges), "--truth", str(truth), "--error-bound", "0.5"]
    argv += ["--outliers", "0.2", "--quiet", "-o"]
    assert main([*argv, str(tmp_path / "serial.json")]) == 0
    before = set(multiprocessing.active_children())  # the module's cluster, if it runs
    assert main([*argv, str(tmp_path / "dask.json"), "--executor", "dask"]) == 0  # every core
    serial, dask = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("serial", "dask"))
    # the cluster's workers, not --jobs' default 1
    assert (serial["timing"]["jobs"], dask["timing"]["jobs"]) == (1, usable_cores())
    for doc in (serial, dask):
        doc.pop("timing")
        doc["settings"].pop("jobs")
        for b in doc["beacons"]:
            b.pop("elapsed")
    assert dask == serial
    assert set(multiprocessing.active_children()) <= before  # its cluster was closed


def _environ(name: str) -> str | None:
    import os

    return os.environ.get(name)


def test_the_local_cluster_workers_run_without_dask_s_malloc_trim_setting(
    dask_pool: Executor,
) -> None:
    # Dask's own default is a 64 kB trim threshold, which slows a search down by half.
    futures = [
        dask_pool.submit(_environ, name) for name in ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS")
    ]
    trim, threads = (f.result() for f in futures)
    assert trim is None
    assert threads == "1"  # Dask's other worker settings are kept
