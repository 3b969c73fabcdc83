"""The built-in pool when its fork server dies, a worker dies, or its manager thread fails.

Every future the pool was given ends (no run waits for ever); a fork server
killed is started again and no task is lost; one that cannot be started
again breaks the pool: the workers alive take the queued tasks, the others
get :class:`PoolBrokenError`, and ``map_beacons`` reports those beacons as
``failed``.  Last, ``sosbox map --jobs 2`` as a real process with its fork
server and a worker killed at random times (two tries of
``benchmarks/bench_pool_faults.py``).  The timeouts are hang guards only.
"""

from __future__ import annotations

import importlib.util
import multiprocessing
import multiprocessing.forkserver
import os
import random
import signal
import sys
import time
from concurrent.futures import Future
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

import sosbox_range.parallel.workers as workers
from sosbox_range import map_beacons
from sosbox_range.parallel.workers import PoolBrokenError, ProcessPerTask, WorkerLostError

ROOT = Path(__file__).resolve().parents[4]
GUARD = 60.0  # seconds: a future not done by then is taken for one pending for ever

pytestmark = pytest.mark.skipif(
    "forkserver" not in multiprocessing.get_all_start_methods(), reason="no fork server here"
)


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


BENCH = _load("bench_pool_faults")


def _outcome(future: Future[Any]) -> Any:
    """The future's result, or its exception (an error if it is not done within GUARD)."""
    exc = future.exception(timeout=GUARD)
    return future.result() if exc is None else exc


def _fork_server() -> int | None:
    servers = [p for p in BENCH.children_of(os.getpid()) if BENCH.FORKSERVER in BENCH.cmdline(p)]
    return servers[0] if servers else None


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _square_slowly(k: int) -> int:
    time.sleep(0.5)
    return k * k


class DeadForkServer:
    """Makes every later start of a forkserver child fail as with a fork server that died."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.monkeypatch = monkeypatch
        self.tried = 0  # the starts tried since :meth:`kill`

    def kill(self) -> None:
        def refuse(fds: Any) -> Any:
            self.tried += 1
            raise EOFError("unexpected EOF")

        self.monkeypatch.setattr(multiprocessing.forkserver, "connect_to_new_process", refuse)


@pytest.fixture
def fork_server(monkeypatch: pytest.MonkeyPatch) -> DeadForkServer:
    """A fork server to kill; the pool tries a start again after 10 ms, twice."""
    monkeypatch.setattr(workers, "START_RETRY_DELAYS", (0.01, 0.01))
    return DeadForkServer(monkeypatch)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the fork server in /proc")
def test_a_killed_fork_server_is_started_again_and_no_task_is_lost() -> None:
    with ProcessPerTask(1, max_tasks_per_child=1) as pool:  # every task starts a worker
        assert pool.submit(pow, 2, 2).result(timeout=GUARD) == 4
        server = _fork_server()
        assert server is not None
        os.kill(server, signal.SIGKILL)
        futures = [pool.submit(pow, k, 2) for k in range(4)]
        assert [_outcome(f) for f in futures] == [0, 1, 4, 9]
    assert _fork_server() not in (None, server)  # multiprocessing started a new one


def test_a_start_that_fails_while_the_fork_server_dies_is_tried_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    real = multiprocessing.forkserver.connect_to_new_process
    failures: list[Exception] = [EOFError("unexpected EOF"), ConnectionRefusedError(111, "no")]

    def dying(fds: Any) -> Any:
        """The dead server's last answer, then its closed socket, then the new server."""
        if failures:
            raise failures.pop(0)
        return real(fds)

    monkeypatch.setattr(multiprocessing.forkserver, "connect_to_new_process", dying)
    with ProcessPerTask(1) as pool:
        futures = [pool.submit(pow, k, 2) for k in range(3)]
        assert [_outcome(f) for f in futures] == [0, 1, 4]
    assert failures == []


def test_a_fork_server_that_cannot_start_again_fails_the_queued_tasks(
    fork_server: DeadForkServer,
) -> None:
    with ProcessPerTask(1) as pool:
        alive = pool.submit(os.getpid).result(timeout=GUARD)
        fork_server.kill()
        assert pool.submit(os.getpid).result(timeout=GUARD) == alive  # no start needed
        lost = pool.submit(_die)
        queued = [pool.submit(pow, k, 2) for k in range(3)]
        assert isinstance(_outcome(lost), WorkerLostError)
        errors = [_outcome(f) for f in queued]
        late = _outcome(pool.submit(pow, 2, 2))  # a broken pool without workers refuses at once
    assert all(isinstance(e, PoolBrokenError) for e in [*errors, late]), errors
    assert fork_server.tried == 3  # one start and its two tries again, then no more
    assert str(errors[0]) == (
        "the worker process could not be started: its fork server died and no new one "
        "started in 3 tries (EOFError: unexpected EOF)"
    )
    assert multiprocessing.active_children() == []


def test_the_workers_alive_take_the_queued_tasks_of_a_broken_pool(
    fork_server: DeadForkServer,
) -> None:
    with ProcessPerTask(2) as pool:
        warm = [pool.submit(time.sleep, 0.3) for _ in range(2)]  # two workers alive
        assert [_outcome(f) for f in warm] == [None, None]
        fork_server.kill()
        lost = pool.submit(_die)
        queued = [pool.submit(_square_slowly, k) for k in range(4)]
        assert isinstance(_outcome(lost), WorkerLostError)
        outcomes = [_outcome(f) for f in queued]
    broken = [o for o in outcomes if isinstance(o, PoolBrokenError)]
    assert len(broken) == 1  # the task the dead worker's replacement would have taken
    assert [o for o in outcomes if o not in broken] == [
        k * k for k, o in enumerate(outcomes) if o not in broken
    ]
    assert fork_server.tried == 3


def test_an_exception_in_the_manager_thread_settles_every_future(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def broken_wait(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("the wait broke")

    monkeypatch.setattr(workers, "wait", broken_wait)
    pool = ProcessPerTask(2)
    futures = [pool.submit(pow, k, 2) for k in range(5)]
    outcomes = [_outcome(f) for f in futures]
    late = _outcome(pool.submit(pow, 2, 2))  # not a RuntimeError from submit: a failed future
    pool.shutdown()
    for error in [*outcomes, late]:
        assert isinstance(error, PoolBrokenError), error
        assert "the pool's manager thread failed (RuntimeError: the wait broke)" in str(error)
    assert multiprocessing.active_children() == []  # the running workers were terminated


def test_a_task_taken_when_a_start_raises_unexpectedly_is_settled(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def odd(fds: Any) -> Any:
        raise ValueError("too many fds")

    monkeypatch.setattr(multiprocessing.forkserver, "connect_to_new_process", odd)
    pool = ProcessPerTask(1)
    futures = [pool.submit(pow, k, 2) for k in range(3)]
    outcomes = [_outcome(f) for f in futures]
    pool.shutdown()
    assert all(isinstance(e, PoolBrokenError) for e in outcomes), outcomes
    assert "manager thread failed (ValueError: too many fds)" in str(outcomes[0])


@pytest.mark.parametrize("fail_fast", [False, True], ids=["default", "fail-fast"])
def test_the_beacons_a_broken_pool_cannot_map_are_failed(
    fail_fast: bool, fork_server: DeadForkServer
) -> None:
    data = BENCH.synthetic_beacons.generate(3, seed=3).measurements
    fork_server.kill()
    with ProcessPerTask(2) as pool:
        res = map_beacons(
            data, error_bound=0.5, outlier_fraction=0.2, executor=pool, fail_fast=fail_fast
        )
    assert [b.status for b in res.beacons] == ["failed"] * 3
    assert all(b.box is None and b.clusters == () for b in res.beacons)
    assert res.beacons[0].message == (
        "the worker process mapping this beacon could not be started: its fork server died "
        "and no new one started in 3 tries (EOFError: unexpected EOF); no result"
    )


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the processes in /proc")
@pytest.mark.parametrize("seed", [11, 12])
def test_sosbox_map_with_its_fork_server_and_a_worker_killed_ends_and_stays_sound(
    seed: int, tmp_path: Path
) -> None:
    ranges = BENCH.write_data(tmp_path, beacons=24)
    reference = BENCH.run_once(ranges, tmp_path / "reference.json", [])
    assert reference.status == 0 and reference.beacons is not None, reference.stderr
    # A run can end before its planned worker kill finds a live worker (after the fork
    # server's kill the pool may finish the beacons in workers it starts later): such a run
    # says nothing about a killed worker, so the kills are drawn again, at most twice.
    for attempt in range(3):
        rng = random.Random(seed + 100 * attempt)
        plan = BENCH.plan_for(rng, window=1.0)
        run = BENCH.run_once(ranges, tmp_path / "killed.json", plan, seed, fail_fast=seed % 2 == 0)
        assert BENCH.problems(run, reference.beacons) == []
        if all(at is not None for _, at in run.kills):
            break
    assert all(at is not None for _, at in run.kills), run.kills  # both were killed
    assert run.status == 1  # the killed worker's beacon failed: exit status 1, hint line
    assert sum(b["status"] == "failed" for b in run.beacons) >= 1
