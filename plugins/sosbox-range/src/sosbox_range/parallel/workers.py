"""An executor whose tasks each run in a worker process of their own (``jobs=N``).

:class:`ProcessPerTask` is a :class:`concurrent.futures.Executor`: at most
``max_workers`` tasks run at a time, each in a child process that runs no
other task meanwhile.  A child that dies before sending its result (the
out-of-memory killer) costs only its task: its future raises
:class:`WorkerLostError`, saying how the process ended, and the next task
gets a new child.  A child that finished its task takes the next one (up to
``max_tasks_per_child``), so the start of a process and its first-use costs
are paid once per worker, not per beacon.  :meth:`ProcessPerTask.stop`
terminates the running children at once (the mapping API calls it on any
exception, Ctrl-C and SIGTERM included).

One manager thread starts the children, hands them tasks, waits for their
results and sets the futures; children ignore SIGINT (the parent handles
Ctrl-C and stops them) and die on SIGTERM.  Whatever ends the manager
thread, every future it was given is settled: an exception in it sets
:class:`PoolBrokenError` on each.

Children are started with an explicit start method (:func:`pool_context`):
forkserver where the platform has it, spawn otherwise, never the platform's
default (fork is unsafe with threads and is no longer Linux's default from
Python 3.14).  The fork server imports :data:`PRELOAD` once, so every child
forks from a warm process that has the engine imported and the range
templates built.  A fork server that dies (killed, or the out-of-memory
killer) is started again by multiprocessing at the next start of a child,
once the dead one can be reaped; until then, a few milliseconds, starts fail
with EOFError or ConnectionRefusedError.  A child that cannot be started is
therefore tried again after :data:`START_RETRY_DELAYS`; a task never reaches
a child that was not started, so trying again cannot run it twice.  If no
child starts, the pool is broken: that task gets :class:`PoolBrokenError`,
the children alive take the queued tasks, and once none is left the queued
tasks get :class:`PoolBrokenError` too.  The children running meanwhile are
not affected (they talk to the parent through their own pipes).

Both methods import the parent's ``__main__`` module in each child: a
script that maps beacons in parallel needs an ``if __name__ ==
"__main__":`` guard, and without one the mapping stops with
:class:`UnguardedMainError` (:func:`exit_if_bootstrapping`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
from collections import deque
from collections.abc import Callable
from concurrent.futures import CancelledError, Executor, Future, InvalidStateError
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.context import BaseContext
from multiprocessing.process import BaseProcess
from typing import Any, ParamSpec, TypeVar, cast

from sosbox.plugin_api import ConfigError
from sosbox_range.parallel.worker_process import (
    UNGUARDED_MAIN_EXIT,
    PoolBrokenError,
    UnguardedMainError,
    WorkerError,
    WorkerLostError,
    death,
    exit_if_bootstrapping,
    serve,
)

__all__ = [
    "PRELOAD",
    "START_RETRY_DELAYS",
    "PoolBrokenError",
    "ProcessPerTask",
    "UnguardedMainError",
    "WorkerError",
    "WorkerLostError",
    "exit_if_bootstrapping",
    "in_daemon",
    "pool_context",
    "resolve_jobs",
    "usable_cores",
]

P = ParamSpec("P")
T = TypeVar("T")

#: Seconds waited before each new try to start a child that could not be started.
START_RETRY_DELAYS = (0.01, 0.05, 0.2, 0.5, 1.0, 2.0)
#: Start failures of a forkserver child that mean its fork server died.
_SERVER_GONE = (EOFError, ConnectionError, FileNotFoundError, ChildProcessError)

_Running = dict[Connection, tuple[Future[Any], "_Worker"]]


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the platform has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(len(os.sched_getaffinity(0)), 1)
    return os.cpu_count() or 1


def resolve_jobs(jobs: Any, where: str | None = None) -> int:
    """``jobs`` checked: an integer ``>= 1``, or 0 for :func:`usable_cores`.

    Raises
    ------
    ConfigError
        Anything else, the message starting with ``where`` (a flag or a file).
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 0:
        prefix = f"{where}: " if where else ""
        raise ConfigError(
            f"{prefix}jobs must be an integer >= 1, or 0 for every core, got {jobs!r}"
        )
    return jobs or usable_cores()


#: Modules the fork server imports before it forks any task
#: (see :mod:`sosbox_range.parallel.preload`).
PRELOAD = ("sosbox_range.parallel.preload",)


def pool_context() -> BaseContext:
    """The context of the built-in pool: forkserver (preloading :data:`PRELOAD`), else spawn."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(list(PRELOAD))
        return ctx
    return multiprocessing.get_context("spawn")


def in_daemon() -> bool:
    """True in a daemonic process (a Dask or multiprocessing pool worker): it may not fork."""
    return bool(multiprocessing.current_process().daemon)


@dataclass
class _Task:
    future: Future[Any]
    fn: Callable[..., Any]
    args: tuple[Any, ...]
    kwargs: dict[str, Any]


@dataclass
class _Worker:
    """A child process and the parent's end of its duplex pipe."""

    process: BaseProcess
    conn: Connection
    done: int = 0


class ProcessPerTask(Executor):
    """Run each submitted call in a worker process of its own, at most ``max_workers`` at a time.

    Parameters
    ----------
    max_workers
        Processes running at once (``>= 1``).
    context
        The multiprocessing context (default: :func:`pool_context`).
    max_tasks_per_child
        Tasks a child runs before it is replaced by a new one (default: no
        limit; 1 gives every task a fresh process).
    """

    def __init__(
        self,
        max_workers: int,
        context: BaseContext | None = None,
        max_tasks_per_child: int | None = None,
    ) -> None:
        if isinstance(max_workers, bool) or not isinstance(max_workers, int) or max_workers < 1:
            raise ConfigError(f"jobs must be a positive integer, got {max_workers!r}")
        limit = max_tasks_per_child
        if limit is not None and (
            isinstance(limit, bool) or not isinstance(limit, int) or limit < 1
        ):
            raise ConfigError(f"max_tasks_per_child must be a positive integer, got {limit!r}")
        self._ctx = context or pool_context()
        self._max = max_workers
        self._limit = limit
        self._todo: deque[_Task] = deque()
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._thread: threading.Thread | None = None
        self._closing = False
        self._stopping = False
        self._halt = threading.Event()  # set by stop(): ends a wait between start tries
        self._broken: PoolBrokenError | None = None  # no worker can be started
        self._crashed: PoolBrokenError | None = None  # the manager thread failed
        self._held: set[Future[Any]] = set()  # every future submitted and not yet done
        self._held_lock = threading.Lock()

    def submit(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        """Schedule ``fn(*args, **kwargs)`` in a worker process.

        After its manager thread failed, the future returned has :class:`PoolBrokenError` set.
        """
        future: Future[T] = Future()
        with self._lock:
            if self._closing:
                if self._crashed is None:
                    raise RuntimeError("cannot submit to a shut-down ProcessPerTask")
                future.set_exception(self._crashed)
                return future
            with self._held_lock:
                self._held.add(future)
            future.add_done_callback(self._forget)
            self._todo.append(_Task(future, fn, args, kwargs))
            if self._thread is None:
                self._thread = threading.Thread(target=self._manage, daemon=True)
                self._thread.start()
        self._wake()
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Accept no more tasks; with ``wait``, return when the running ones are done."""
        with self._lock:
            self._closing = True
            if cancel_futures:
                self._cancel_pending()
        self._wake()
        if wait:
            self._join()

    def stop(self) -> None:
        """Cancel the pending tasks and terminate the running processes, at once."""
        with self._lock:
            self._closing = self._stopping = True
            self._cancel_pending()
        self._halt.set()
        self._wake()
        self._join()

    # ------------------------------------------------------------------ manager thread

    def _manage(self) -> None:
        running: _Running = {}
        idle: list[_Worker] = []
        failure: BaseException | None = None
        try:
            while True:
                while (task := self._next(running, idle)) is not None:
                    self._assign(task, idle, running)
                with self._lock:
                    if self._stopping or (self._closing and not self._todo and not running):
                        return
                for ready in wait([self._wake_r, *running]):
                    conn = cast(Connection, ready)
                    if conn is self._wake_r:
                        while conn.poll():
                            conn.recv_bytes()
                        continue
                    future, worker = running.pop(conn)
                    if self._settle(future, worker):
                        self._release(worker, idle)
        except BaseException as exc:  # a bug or a dead resource: the futures must still end
            failure = exc
        finally:
            with self._lock:
                self._closing = True
                self._todo.clear()
                if failure is not None:
                    cause = f"{type(failure).__name__}: {failure}"
                    self._crashed = PoolBrokenError(
                        f"was lost: the pool's manager thread failed ({cause})"
                    )
            self._settle_held(self._crashed)
            for _, worker in running.values():
                worker.process.terminate()
            for _, worker in running.values():
                _close(worker)
            for worker in idle:
                _retire(worker)
            self._wake_r.close()

    def _next(self, running: _Running, idle: list[_Worker]) -> _Task | None:
        """The next task a worker can take now (an idle one, else a new one), or None.

        A broken pool starts no worker: its tasks wait for an idle one, and
        once no worker is left they get the pool's :class:`PoolBrokenError`.
        """
        with self._lock:
            if self._stopping:
                return None
            if self._broken is not None and not running and not idle:
                while self._todo:
                    _fail(self._todo.popleft().future, self._broken)
                return None
            free = len(idle) if self._broken is not None else self._max - len(running)
            while self._todo and free > 0:
                task = self._todo.popleft()
                if task.future.set_running_or_notify_cancel():
                    return task
            return None

    def _assign(self, task: _Task, idle: list[_Worker], running: _Running) -> None:
        """Send ``task`` to an idle worker, else a new one; set its error if that fails.

        An idle worker that died meanwhile is replaced; a new worker that cannot
        take the task is settled by its exit status (:meth:`_settle`).
        """
        while idle:
            worker = idle.pop()
            if self._send(task, worker, idle, running):
                return
            _close(worker)  # it died while idle: the task goes to another
        if self._broken is not None:
            task.future.set_exception(self._broken)
            return
        try:
            fresh = self._spawn()
        except PoolBrokenError as exc:
            self._broken = exc
            task.future.set_exception(exc)
            return
        if not self._send(task, fresh, idle, running):
            running[fresh.conn] = (task.future, fresh)

    def _send(self, task: _Task, worker: _Worker, idle: list[_Worker], running: _Running) -> bool:
        """Hand ``task`` to ``worker``; False if its pipe is broken (the worker is gone)."""
        try:
            worker.conn.send((task.fn, task.args, task.kwargs))
        except (OSError, EOFError):
            return False
        except Exception as exc:  # the task does not pickle; the worker read nothing
            task.future.set_exception(WorkerError(f"cannot send the task to a worker ({exc})"))
            idle.append(worker)
            return True
        running[worker.conn] = (task.future, worker)
        return True

    def _spawn(self) -> _Worker:
        """A new worker, tried again after each of :data:`START_RETRY_DELAYS` if it fails.

        Raises
        ------
        PoolBrokenError
            No try started one (or :meth:`stop` was called meanwhile).
        """
        error: BaseException | None = None
        for delay in (*START_RETRY_DELAYS, None):
            here, there = self._ctx.Pipe(duplex=True)
            child = self._ctx.Process(  # type: ignore[attr-defined]
                target=serve, args=(there,), daemon=True
            )
            try:
                child.start()
            except (OSError, EOFError) as exc:
                here.close()
                error = exc
            else:
                return _Worker(child, here)
            finally:
                there.close()
            if delay is None or self._halt.wait(delay):
                break
        raise PoolBrokenError(self._unstartable(error))

    def _unstartable(self, error: BaseException | None) -> str:
        """Why no worker could be started, for :class:`PoolBrokenError`."""
        cause = f"{type(error).__name__}: {error}"
        tries = len(START_RETRY_DELAYS) + 1
        if self._ctx.get_start_method() == "forkserver" and isinstance(error, _SERVER_GONE):
            return (
                f"could not be started: its fork server died and no new one started "
                f"in {tries} tries ({cause})"
            )
        return f"could not be started in {tries} tries ({cause})"

    def _settle(self, future: Future[Any], worker: _Worker) -> bool:
        """Set ``future`` from what ``worker`` sent; True if the worker lives on for the next task.

        If the worker died first: :class:`UnguardedMainError` for its exit status
        :data:`UNGUARDED_MAIN_EXIT`, else :class:`WorkerLostError`.
        """
        try:
            ok, value = worker.conn.recv()
        except (EOFError, OSError):
            _close(worker)
            code = worker.process.exitcode
            if code == UNGUARDED_MAIN_EXIT:
                future.set_exception(UnguardedMainError())
            else:
                forkserver = self._ctx.get_start_method() == "forkserver"
                future.set_exception(WorkerLostError(death(code, forkserver)))
            return False
        if ok:
            future.set_result(value)
        else:
            future.set_exception(value)
        return True

    def _settle_held(self, error: PoolBrokenError | None) -> None:
        """End every future not done yet: with ``error``, else cancelled (the pool stopped)."""
        with self._held_lock:
            held = list(self._held)
        for future in held:
            if error is not None:
                _fail(future, error)
            elif future.running():
                _fail(future, CancelledError())
            else:
                _cancel(future)

    def _release(self, worker: _Worker, idle: list[_Worker]) -> None:
        """Keep a worker that finished a task for the next one, or retire it at its limit."""
        worker.done += 1
        if self._limit is not None and worker.done >= self._limit:
            _retire(worker)
        else:
            idle.append(worker)

    def _forget(self, future: Future[Any]) -> None:
        with self._held_lock:
            self._held.discard(future)

    def _cancel_pending(self) -> None:
        while self._todo:
            _cancel(self._todo.popleft().future)

    def _wake(self) -> None:
        with contextlib.suppress(OSError):
            self._wake_w.send_bytes(b"")

    def _join(self) -> None:
        thread = self._thread
        if thread is not None:
            thread.join()
        with contextlib.suppress(OSError):
            self._wake_w.close()


def _fail(future: Future[Any], error: BaseException) -> None:
    """Set ``error`` on ``future`` unless it is done (or a caller cancelled it meanwhile)."""
    with contextlib.suppress(InvalidStateError):
        if not future.done():
            future.set_exception(error)


def _cancel(future: Future[Any]) -> None:
    """Cancel a pending ``future`` and tell its waiters (``as_completed`` yields it)."""
    if future.cancel():
        with contextlib.suppress(RuntimeError):  # its waiters were told already
            future.set_running_or_notify_cancel()


def _retire(worker: _Worker) -> None:
    """Tell an idle worker to stop and wait for it (terminated if it does not stop)."""
    with contextlib.suppress(OSError, EOFError, ValueError):
        worker.conn.send(None)
    worker.process.join(timeout=5)
    if worker.process.exitcode is None:
        worker.process.terminate()
    _close(worker)


def _close(worker: _Worker) -> None:
    """Join the worker's (ending) process and close its pipe."""
    worker.process.join()
    worker.conn.close()
