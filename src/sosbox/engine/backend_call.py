"""The engine's one way to the backend: deadline, answer checks, failure policy.

The backend is not trusted.  Every answer is checked
(:func:`~sosbox.core.decisions.checked_decisions`); a call that raises or
returns a malformed answer either stops the search with a
:class:`~sosbox.errors.BackendError` or leaves its problems undecided
(setting ``on_backend_error``); neither prunes anything.  With a
``time_budget``, calls run in a worker thread and are abandoned at the
deadline (:class:`DeadlineCaller`).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from sosbox.backends.base import Backend, backend_failure, backend_label, own_solver_errors
from sosbox.core.box import FloatArray
from sosbox.core.decisions import Decisions, checked_decisions
from sosbox.core.settings import Settings
from sosbox.engine.result import StopReason
from sosbox.errors import BackendError

__all__ = ["BackendCall", "DeadlineCaller", "StopSearch"]

Decide = Callable[[FloatArray], object]


class StopSearch(Exception):  # noqa: N818 - a control-flow signal, not an error
    """A guard fired: the search ends with ``stop_reason = reason``."""

    def __init__(self, reason: StopReason) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class _Job:
    """One ``decide`` call handed to the worker thread."""

    problems: FloatArray
    done: threading.Event = field(default_factory=threading.Event)
    answer: object = None
    error: BaseException | None = None

    def run(self, decide: Decide) -> None:
        try:
            self.answer = decide(self.problems)
        except BaseException as exc:  # re-raised in the searching thread
            self.error = exc
        finally:
            self.done.set()


def _work(jobs: queue.SimpleQueue[_Job | None], decide: Decide) -> None:
    while (job := jobs.get()) is not None:
        job.run(decide)


class DeadlineCaller:
    """Calls ``decide``, within a deadline when there is one.

    Without a deadline the call runs in the searching thread.  With one, calls
    run one at a time in a daemon worker thread; if a call has not returned by
    the deadline, :class:`StopSearch` ends the search (``"time_budget"``) and
    the call is abandoned: Python cannot stop a thread, so it runs on until
    ``decide`` returns, its answer is discarded, and it does not keep the
    process alive.  Exceptions of the call (``KeyboardInterrupt`` included)
    are re-raised in the searching thread.
    """

    def __init__(self, decide: Decide, deadline: float | None) -> None:
        self.decide = decide
        self.deadline = deadline
        self._jobs: queue.SimpleQueue[_Job | None] | None = None

    def __call__(self, problems: FloatArray) -> object:
        if self.deadline is None:
            return self.decide(problems)
        remaining = self.deadline - time.perf_counter()
        if remaining <= 0.0:
            raise StopSearch(StopReason.TIME_BUDGET)
        job = _Job(problems)
        self._queue().put(job)
        if not job.done.wait(min(remaining, threading.TIMEOUT_MAX)):
            raise StopSearch(StopReason.TIME_BUDGET)
        if job.error is not None:
            raise job.error
        return job.answer

    def _queue(self) -> queue.SimpleQueue[_Job | None]:
        if self._jobs is None:
            jobs: queue.SimpleQueue[_Job | None] = queue.SimpleQueue()
            worker = threading.Thread(
                target=_work, args=(jobs, self.decide), name="sosbox-backend", daemon=True
            )
            worker.start()
            self._jobs = jobs
        return self._jobs

    def close(self) -> None:
        """Let the worker thread end once its current call (if any) returns."""
        if self._jobs is not None:
            self._jobs.put(None)
            self._jobs = None


class BackendCall:
    """``backend.decide`` for one search, checked, with its deadline and failure policy.

    Parameters
    ----------
    backend
        The search's backend; it must have a callable ``decide``.
    dim
        Number of unknowns ``n`` (problems are ``(K, n+1, n+1)``).
    settings
        ``time_budget`` (the deadline starts now) and ``on_backend_error``.

    Attributes
    ----------
    failed
        Problems of calls that failed under ``on_backend_error = "undecided"``.
    """

    def __init__(self, backend: Backend, dim: int, settings: Settings) -> None:
        self.backend = backend
        self.who = backend_label(backend)
        if not callable(getattr(backend, "decide", None)):
            raise BackendError(f"{self.who} has no decide() method")
        self.dim = dim
        self.on_error = settings.on_backend_error
        self.deadline = (
            time.perf_counter() + settings.time_budget if settings.time_budget is not None else None
        )
        self.caller = DeadlineCaller(backend.decide, self.deadline)
        self.failed = 0

    def decide(self, problems: FloatArray) -> Decisions:
        """The backend's checked answer; on a failure, stop or leave every problem undecided."""
        K = problems.shape[0]
        try:
            return checked_decisions(self.caller(problems), K, self.dim, self.who)
        except StopSearch:
            raise
        except Exception as exc:
            if self.on_error == "stop":
                raise backend_failure(self.who, exc) from exc
            self.failed += K
            return Decisions.empty(K, self.dim)

    def check_time(self) -> None:
        """Raise :class:`StopSearch` (``"time_budget"``) once the deadline has passed."""
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise StopSearch(StopReason.TIME_BUDGET)

    def solver_errors(self) -> int:
        """Solves that raised: the backend's declared count (:func:`own_solver_errors`)
        plus :attr:`failed`."""
        return own_solver_errors(self.backend) + self.failed

    def close(self) -> None:
        """End the worker thread (if any) once its current call returns."""
        self.caller.close()
