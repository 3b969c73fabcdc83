"""What runs in a worker of :class:`~sosbox_range.parallel.workers.ProcessPerTask`; its errors.

:func:`serve` is the worker's loop; :func:`exit_if_bootstrapping` ends a
worker that imports an unguarded ``__main__``; the errors are those the
pool sets on a task's future; :func:`death` says how a worker ended.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
from multiprocessing.connection import Connection
from typing import Any

from sosbox.plugin_api import SosboxError

__all__ = [
    "UNGUARDED_MAIN_EXIT",
    "PoolBrokenError",
    "UnguardedMainError",
    "WorkerError",
    "WorkerLostError",
    "death",
    "exit_if_bootstrapping",
    "serve",
]

#: Exit status of a child that found the parent's ``__main__`` mapping beacons unguarded.
UNGUARDED_MAIN_EXIT = 86
_UNGUARDED = (
    "map_beacons(jobs > 1) ran while a worker process imported the main module: "
    'put the call under `if __name__ == "__main__":` (worker processes import the '
    "script that started them)"
)
#: The exit status a forkserver child reports when its fork server died before it.
_UNKNOWN_STATUS = 255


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


class PoolBrokenError(WorkerLostError):
    """The pool has no worker left for the task and can start none (its fork server died).

    Also set on every task outstanding when the pool's manager thread fails.
    """


def exit_if_bootstrapping() -> None:
    """End this process with :data:`UNGUARDED_MAIN_EXIT` if it is a child importing ``__main__``.

    A spawn or forkserver child imports the parent's main module before it
    runs its task; a script whose module level maps beacons in parallel would
    start a pool again there.  The child says why on stderr in one line and
    exits at once (no traceback); the pool turns that status into
    :class:`UnguardedMainError` in the parent.
    """
    if getattr(multiprocessing.current_process(), "_inheriting", False):
        print(f"sosbox: error: {_UNGUARDED}", file=sys.stderr)
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(UNGUARDED_MAIN_EXIT)


def serve(conn: Connection) -> None:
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


def death(exitcode: int | None, forkserver: bool = False) -> str:
    """How a child process ended, in words (``forkserver``: it was started by a fork server)."""
    if forkserver and exitcode == _UNKNOWN_STATUS:
        return (
            f"ended before sending a result (exit status {exitcode}: unknown, "
            "its fork server had died)"
        )
    if exitcode is None or exitcode >= 0:
        return f"exited with status {exitcode} before sending a result"
    try:
        name = signal.Signals(-exitcode).name
    except ValueError:
        name = f"signal {-exitcode}"
    hint = " (e.g. by the out-of-memory killer)" if -exitcode == signal.SIGKILL else ""
    return f"was killed by {name}{hint}"
