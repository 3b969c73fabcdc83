"""An executor that runs every task in a process of its own (``jobs=N``).

:class:`ProcessPerTask` is a :class:`concurrent.futures.Executor`: at most
``max_workers`` tasks run at a time, each in a fresh child process.  A child
that dies before sending its result (the out-of-memory killer) costs only its
task: its future raises :class:`WorkerLostError`, saying how the process ended.
:meth:`ProcessPerTask.stop` terminates the running children at once (the
mapping API calls it on any exception, Ctrl-C and SIGTERM included).

One manager thread starts the children, waits for their results and sets
the futures; children ignore SIGINT (the parent handles Ctrl-C and stops
them) and die on SIGTERM.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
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

__all__ = ["ProcessPerTask", "WorkerError", "WorkerLostError", "resolve_jobs", "usable_cores"]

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


class WorkerError(SosboxError):
    """A task's process could not be started or could not send its result back."""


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


class ProcessPerTask(Executor):
    """Run each submitted call in a new process, at most ``max_workers`` at a time.

    Parameters
    ----------
    max_workers
        Processes running at once (``>= 1``).
    context
        The multiprocessing context (default: the platform's start method).
    """

    def __init__(self, max_workers: int, context: BaseContext | None = None) -> None:
        if isinstance(max_workers, bool) or not isinstance(max_workers, int) or max_workers < 1:
            raise ConfigError(f"jobs must be a positive integer, got {max_workers!r}")
        self._ctx = context or multiprocessing.get_context()
        self._max = max_workers
        self._todo: deque[_Task] = deque()
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._thread: threading.Thread | None = None
        self._closing = False
        self._stopping = False

    def submit(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        """Schedule ``fn(*args, **kwargs)`` in a process of its own."""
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
        running: dict[Connection, tuple[Future[Any], BaseProcess]] = {}
        try:
            while True:
                with self._lock:
                    if self._stopping:
                        return
                    while self._todo and len(running) < self._max:
                        task = self._todo.popleft()
                        if task.future.set_running_or_notify_cancel():
                            self._start(task, running)
                    if self._closing and not self._todo and not running:
                        return
                for ready in wait([self._wake_r, *running]):
                    conn = cast(Connection, ready)
                    if conn is self._wake_r:
                        while conn.poll():
                            conn.recv_bytes()
                        continue
                    future, proc = running.pop(conn)
                    _settle(future, conn, proc)
        finally:
            for _, proc in running.values():
                proc.terminate()
            for conn, (future, proc) in running.items():
                proc.join()
                conn.close()
                future.set_exception(CancelledError())
            with self._lock:
                self._closing = True
                self._cancel_pending()
            self._wake_r.close()

    def _start(
        self, task: _Task, running: dict[Connection, tuple[Future[Any], BaseProcess]]
    ) -> None:
        receiver, sender = self._ctx.Pipe(duplex=False)
        child = self._ctx.Process(  # type: ignore[attr-defined]
            target=_child, args=(sender, task.fn, task.args, task.kwargs), daemon=True
        )
        try:
            child.start()
        except OSError as exc:
            receiver.close()
            task.future.set_exception(WorkerError(f"cannot start a worker process ({exc})"))
            return
        finally:
            sender.close()
        running[receiver] = (task.future, child)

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


def _child(
    conn: Connection, fn: Callable[..., Any], args: tuple[Any, ...], kwargs: dict[str, Any]
) -> None:
    """In the child process: run the task, send ``(True, result)`` or ``(False, error)``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    payload: tuple[bool, Any]
    try:
        payload = (True, fn(*args, **kwargs))
    except Exception as exc:
        payload = (False, exc)
    try:
        conn.send(payload)
    except Exception as exc:  # an unpicklable result or exception (nothing was sent)
        error = WorkerError(f"cannot send the result back ({exc})")
        with contextlib.suppress(Exception):
            conn.send((False, error))
    finally:
        conn.close()


def _settle(future: Future[Any], conn: Connection, proc: BaseProcess) -> None:
    """Set ``future`` from what a finished child sent; WorkerLostError if it died first."""
    try:
        ok, value = conn.recv()
    except (EOFError, OSError):
        ok, value = None, None
    finally:
        conn.close()
    proc.join()
    if ok is None:
        future.set_exception(WorkerLostError(_death(proc.exitcode)))
    elif ok:
        future.set_result(value)
    else:
        future.set_exception(value)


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
