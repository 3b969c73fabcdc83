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
Ctrl-C and stops them) and die on SIGTERM.

Children are started with an explicit start method (:func:`pool_context`):
forkserver where the platform has it, spawn otherwise, never the platform's
default (fork is unsafe with threads and is no longer Linux's default from
Python 3.14).  The fork server imports :data:`PRELOAD` once, so every child
forks from a warm process that has the engine imported and the range
templates built.  Both methods import the parent's ``__main__`` module in
each child: a script that maps beacons in parallel needs an ``if __name__ ==
"__main__":`` guard, and without one the mapping stops with
:class:`UnguardedMainError` (:func:`exit_if_bootstrapping`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
from collections import deque
from collections.abc import Callable
from concurrent.futures import CancelledError, Executor, Future
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.context import BaseContext
from multiprocessing.process import BaseProcess
from typing import Any, ParamSpec, TypeVar, cast

from sosbox.plugin_api import ConfigError, SosboxError

__all__ = [
    "PRELOAD",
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


#: Modules the fork server imports before it forks any task (see :mod:`sosbox_range.preload`).
PRELOAD = ("sosbox_range.preload",)
#: Exit status of a child that found the parent's ``__main__`` mapping beacons unguarded.
UNGUARDED_MAIN_EXIT = 86
_UNGUARDED = (
    "map_beacons(jobs > 1) ran while a worker process imported the main module: "
    'put the call under `if __name__ == "__main__":` (worker processes import the '
    "script that started them)"
)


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


def exit_if_bootstrapping() -> None:
    """End this process with :data:`UNGUARDED_MAIN_EXIT` if it is a child importing ``__main__``.

    A spawn or forkserver child imports the parent's main module before it
    runs its task; a script whose module level maps beacons in parallel would
    start a pool again there.  The child says why on stderr in one line and
    exits at once (no traceback); :class:`ProcessPerTask` turns that status
    into :class:`UnguardedMainError` in the parent.
    """
    if getattr(multiprocessing.current_process(), "_inheriting", False):
        print(f"sosbox: error: {_UNGUARDED}", file=sys.stderr)
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(UNGUARDED_MAIN_EXIT)


class WorkerError(SosboxError):
    """A task's process could not be started or could not send its result back."""


class UnguardedMainError(WorkerError):
    """A worker process imported a ``__main__`` module that maps beacons without a guard."""

    def __init__(self) -> None:
        super().__init__(_UNGUARDED)


class WorkerLostError(WorkerError):
    """A task's process died before sending a result; ``how`` says how it ended."""

    def __init__(self, how: str) -> None:
        super().__init__(f"the worker process {how}")
        self.how = how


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

    def submit(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        """Schedule ``fn(*args, **kwargs)`` in a worker process."""
        future: Future[T] = Future()
        with self._lock:
            if self._closing:
                raise RuntimeError("cannot submit to a shut-down ProcessPerTask")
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
        self._wake()
        self._join()

    # ------------------------------------------------------------------ manager thread

    def _manage(self) -> None:
        running: dict[Connection, tuple[Future[Any], _Worker]] = {}
        idle: list[_Worker] = []
        try:
            while True:
                with self._lock:
                    if self._stopping:
                        return
                    while self._todo and len(running) < self._max:
                        task = self._todo.popleft()
                        if task.future.set_running_or_notify_cancel():
                            self._assign(task, idle, running)
                    if self._closing and not self._todo and not running:
                        return
                for ready in wait([self._wake_r, *running]):
                    conn = cast(Connection, ready)
                    if conn is self._wake_r:
                        while conn.poll():
                            conn.recv_bytes()
                        continue
                    future, worker = running.pop(conn)
                    if _settle(future, worker):
                        self._release(worker, idle)
        finally:
            for _, worker in running.values():
                worker.process.terminate()
            for future, worker in running.values():
                _close(worker)
                future.set_exception(CancelledError())
            for worker in idle:
                _retire(worker)
            with self._lock:
                self._closing = True
                self._cancel_pending()
            self._wake_r.close()

    def _assign(
        self,
        task: _Task,
        idle: list[_Worker],
        running: dict[Connection, tuple[Future[Any], _Worker]],
    ) -> None:
        """Send ``task`` to an idle worker, else a new one; set its error if that fails.

        An idle worker that died meanwhile is replaced; a new worker that cannot
        take the task is settled by its exit status (:func:`_settle`).
        """
        while idle:
            worker = idle.pop()
            if self._send(task, worker, idle, running):
                return
            _close(worker)  # it died while idle: the task goes to another
        fresh = self._spawn(task.future)
        if fresh is not None and not self._send(task, fresh, idle, running):
            running[fresh.conn] = (task.future, fresh)

    def _send(
        self,
        task: _Task,
        worker: _Worker,
        idle: list[_Worker],
        running: dict[Connection, tuple[Future[Any], _Worker]],
    ) -> bool:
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

    def _spawn(self, future: Future[Any]) -> _Worker | None:
        here, there = self._ctx.Pipe(duplex=True)
        child = self._ctx.Process(  # type: ignore[attr-defined]
            target=_serve, args=(there,), daemon=True
        )
        try:
            child.start()
        except OSError as exc:
            here.close()
            future.set_exception(WorkerError(f"cannot start a worker process ({exc})"))
            return None
        finally:
            there.close()
        return _Worker(child, here)

    def _release(self, worker: _Worker, idle: list[_Worker]) -> None:
        """Keep a worker that finished a task for the next one, or retire it at its limit."""
        worker.done += 1
        if self._limit is not None and worker.done >= self._limit:
            _retire(worker)
        else:
            idle.append(worker)

    def _cancel_pending(self) -> None:
        while self._todo:
            self._todo.popleft().future.cancel()

    def _wake(self) -> None:
        with contextlib.suppress(OSError):
            self._wake_w.send_bytes(b"")

    def _join(self) -> None:
        thread = self._thread
        if thread is not None:
            thread.join()
        with contextlib.suppress(OSError):
            self._wake_w.close()


def _serve(conn: Connection) -> None:
    """In the child process: run tasks from ``conn`` until told to stop, sending each result.

    Each result goes back as ``(True, value)`` or ``(False, error)``; ``None``
    from the parent (or its end closed) ends the loop.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        while True:
            try:
                task = conn.recv()
            except (EOFError, OSError):
                return
            except Exception as exc:  # e.g. a class the parent defined in an unimportable module
                error = WorkerError(f"cannot load the task in a worker process ({exc!r})")
                conn.send((False, error))
                continue
            if task is None:
                return
            fn, args, kwargs = task
            payload: tuple[bool, Any]
            try:
                payload = (True, fn(*args, **kwargs))
            except Exception as exc:
                payload = (False, exc)
            try:
                conn.send(payload)
            except (OSError, EOFError):
                return
            except Exception as exc:  # an unpicklable result or exception (nothing was sent)
                conn.send((False, WorkerError(f"cannot send the result back ({exc})")))
    finally:
        conn.close()


def _settle(future: Future[Any], worker: _Worker) -> bool:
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
            future.set_exception(WorkerLostError(_death(code)))
        return False
    if ok:
        future.set_result(value)
    else:
        future.set_exception(value)
    return True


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


def _death(exitcode: int | None) -> str:
    """How a child process ended, in words."""
    if exitcode is None or exitcode >= 0:
        return f"exited with status {exitcode} before sending a result"
    try:
        name = signal.Signals(-exitcode).name
    except ValueError:
        name = f"signal {-exitcode}"
    hint = " (e.g. by the out-of-memory killer)" if -exitcode == signal.SIGKILL else ""
    return f"was killed by {name}{hint}"
