"""The executor seam of ``map_beacons``: any Executor gives the serial results."""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

import numpy as np
import pytest
import synthetic

from sosbox.plugin_api import ConfigError
from sosbox_range import BeaconData, Measurements, map_beacons
from sosbox_range.mapping.results import BeaconResult, MappingResult, summary
from sosbox_range.output.document import to_dict
from sosbox_range.parallel.workers import (
    ProcessPerTask,
    WorkerLostError,
    resolve_jobs,
    usable_cores,
)

BEACONS = np.array([[3.1, -2.2], [-6.4, 4.9], [14.3, 7.6], [0.4, 0.9]])


def _data() -> Measurements:
    pos = synthetic.lawnmower()
    return Measurements(
        "synthetic",
        2,
        tuple(BeaconData(str(k), pos, synthetic.ranges(pos, b)) for k, b in enumerate(BEACONS)),
    )


def _key(result: MappingResult) -> list[tuple[Any, ...]]:
    out = []
    for b in result.beacons:
        assert isinstance(b, BeaconResult)
        clusters = [(c.lo, c.hi, c.support, c.outliers) for c in b.clusters]
        out.append((b.id, b.box, clusters, b.leaves, b.stats, b.status, b.leaf_kinds))
    return out


@pytest.fixture(scope="module")
def serial() -> MappingResult:
    return map_beacons(_data(), outlier_fraction=0.05, min_size=0.05)


@pytest.mark.parametrize(
    "make",
    [
        lambda: ThreadPoolExecutor(max_workers=2),
        lambda: ProcessPoolExecutor(max_workers=2),
        lambda: ProcessPerTask(2),
    ],
    ids=["threads", "processes", "process-per-task"],
)
def test_any_executor_gives_the_serial_results_in_order(make: Any, serial: MappingResult) -> None:
    seen: list[str] = []
    executor: Executor = make()
    with executor:
        res = map_beacons(
            _data(),
            outlier_fraction=0.05,
            min_size=0.05,
            executor=executor,
            on_result=lambda b: seen.append(b.id),
        )
        assert executor.submit(len, "abc").result() == 3  # still usable: not shut down
    assert _key(res) == _key(serial)
    assert [b.id for b in res.beacons] == [str(k) for k in range(len(BEACONS))]
    assert sorted(seen) == sorted(b.id for b in res.beacons)
    # Workers send summaries back: no leaves, the same JSON.
    assert all(isinstance(b, BeaconResult) and b.search is None for b in res.beacons)
    assert all(isinstance(b, BeaconResult) and b.search is not None for b in serial.beacons)
    assert _json(res) == _json(serial)


def _json(result: MappingResult) -> list[dict[str, Any]]:
    beacons = to_dict(result)["beacons"]
    for b in beacons:
        b.pop("elapsed", None)
    return beacons


def test_summaries_are_small_and_the_search_is_kept_on_request(serial: MappingResult) -> None:
    first = serial.beacons[0]
    assert isinstance(first, BeaconResult)
    small = summary(first)
    assert isinstance(small, BeaconResult) and small.search is None
    assert all(c.leaves == () for c in small.clusters) and small.box == first.box
    assert len(pickle.dumps(small)) < len(pickle.dumps(first))
    with ThreadPoolExecutor(max_workers=2) as pool:
        kept = map_beacons(
            _data(), outlier_fraction=0.05, min_size=0.05, executor=pool, keep_search=True
        )
    assert all(isinstance(b, BeaconResult) and b.search is not None for b in kept.beacons)
    lean = map_beacons(_data(), outlier_fraction=0.05, min_size=0.05, keep_search=False)
    assert all(isinstance(b, BeaconResult) and b.search is None for b in lean.beacons)


def test_baselines_run_through_an_executor(serial: MappingResult) -> None:
    with ThreadPoolExecutor(max_workers=2) as pool:
        res = map_beacons(_data(), method="robust-lm", executor=pool)
    direct = map_beacons(_data(), method="robust-lm")
    assert [b.estimate for b in res.beacons] == [b.estimate for b in direct.beacons]


def _die(code: int) -> None:
    os.kill(os.getpid(), code)


def test_process_per_task_is_an_executor() -> None:
    with ProcessPerTask(2) as pool:
        futures = [pool.submit(pow, k, 2) for k in range(5)]
        lost = pool.submit(_die, signal.SIGKILL)
        assert [f.result() for f in futures] == [0, 1, 4, 9, 16]
        with pytest.raises(WorkerLostError, match="killed by SIGKILL"):
            lost.result()
        with pytest.raises(ZeroDivisionError):
            pool.submit(divmod, 1, 0).result()
    assert multiprocessing.active_children() == []
    with pytest.raises(RuntimeError, match="shut-down"):
        pool.submit(pow, 2, 2)


def test_a_broken_pool_fails_the_beacons_it_lost() -> None:
    data = _data()

    class Killing(ThreadPoolExecutor):
        """Its first task is lost as a process pool loses a killed worker's."""

        def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Any:
            from concurrent.futures import Future
            from concurrent.futures.process import BrokenProcessPool

            if args[0].id == "1":
                future: Future[Any] = Future()
                future.set_exception(BrokenProcessPool("a worker was terminated abruptly"))
                return future
            return super().submit(fn, *args, **kwargs)

    with Killing(max_workers=2) as pool:
        res = map_beacons(data, min_size=0.05, executor=pool)
    b = res.beacon("1")
    assert b.status == "failed" and b.box is None
    assert "the executor mapping this beacon broke" in b.message
    assert all(r.status == "ok" for r in res.beacons if r.id != "1")


def test_jobs_zero_means_every_usable_core(serial: MappingResult) -> None:
    cores = usable_cores()
    assert resolve_jobs(0) == cores >= 1 and resolve_jobs(3) == 3
    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(ConfigError, match="jobs must be an integer >= 1, or 0"):
            resolve_jobs(bad)
    res = map_beacons(_data(), outlier_fraction=0.05, min_size=0.05, jobs=0)
    assert res.jobs == cores
    assert _key(res) == _key(serial)
