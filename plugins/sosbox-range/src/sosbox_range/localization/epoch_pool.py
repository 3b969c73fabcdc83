"""The epochs' searches, here or in parallel: contiguous chunks of epochs as tasks.

An epoch's search needs only its own window of ranges (an
:class:`~sosbox_range.localization.epochs.Epoch` carries them), so chunks of
epochs are independent tasks whose windows overlap in the ranges they hold,
and the boxes are the same for any number of jobs or any executor.  The tube
contraction and the estimates run afterwards, over all epochs, in this
process.

A chunk whose worker is lost or whose executor breaks gives its epochs no
box (status ``failed``); the tube may still bound them from their
neighbours, soundly.  Any other error in a task propagates.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from concurrent.futures import BrokenExecutor, Executor, Future, as_completed

from sosbox_range.localization.epoch_search import EpochBox
from sosbox_range.localization.epochs import Epoch
from sosbox_range.parallel.worker_process import UnguardedMainError, WorkerLostError
from sosbox_range.parallel.workers import ProcessPerTask

__all__ = ["CHUNKS_PER_WORKER", "chunks_of", "search_epochs"]

#: Chunks per worker: enough to balance epochs of unequal cost, few enough that a
#: process per chunk costs little against its searches.
CHUNKS_PER_WORKER = 4

#: ``epoch -> its box``; picklable (a module-level function or a partial of one) to run in workers.
SearchOne = Callable[[Epoch], EpochBox]


def chunks_of(count: int, pieces: int) -> list[range]:
    """``range(count)`` in at most ``pieces`` contiguous, non-empty chunks of near-equal size."""
    pieces = max(1, min(pieces, count))
    edges = [round(k * count / pieces) for k in range(pieces + 1)]
    return [range(a, b) for a, b in itertools.pairwise(edges) if b > a]


def _search_chunk(search_one: SearchOne, epochs: Sequence[Epoch]) -> list[EpochBox]:
    return [search_one(e) for e in epochs]


def _failed(epoch: Epoch) -> EpochBox:
    return EpochBox(epoch.t, None, None, len(epoch), 0, None, 0, "failed", None, 0.0)


def search_epochs(
    search_one: SearchOne,
    epochs: Sequence[Epoch],
    *,
    jobs: int = 1,
    executor: Executor | None = None,
) -> list[EpochBox]:
    """Every epoch's box, in epoch order: in this process (``jobs == 1``, no executor),
    in ``jobs`` worker processes, or as tasks of ``executor`` (e.g. Dask's).

    Parameters
    ----------
    search_one
        One epoch's search (picklable when run elsewhere).
    epochs
        The epochs, each with its window's ranges.
    jobs
        Worker processes of the built-in pool (>= 1; 1: this process).
    executor
        Any :class:`concurrent.futures.Executor`; used instead of the pool.
    """
    if executor is None and (jobs <= 1 or len(epochs) <= 1):
        return _search_chunk(search_one, epochs)
    if executor is not None:
        workers = max(jobs, 1)
        return _run(executor, search_one, epochs, workers)
    pool = ProcessPerTask(jobs)
    try:
        boxes = _run(pool, search_one, epochs, jobs)
    except BaseException:
        pool.stop()
        raise
    pool.shutdown()
    return boxes


def _run(
    executor: Executor, search_one: SearchOne, epochs: Sequence[Epoch], workers: int
) -> list[EpochBox]:
    """The chunks as tasks of ``executor``; on any exception the tasks not started are cancelled."""
    chunks = chunks_of(len(epochs), CHUNKS_PER_WORKER * workers)
    tasks: dict[Future[list[EpochBox]], range] = {}
    boxes: list[EpochBox | None] = [None] * len(epochs)
    try:
        for chunk in chunks:
            part = [epochs[k] for k in chunk]
            tasks[executor.submit(_search_chunk, search_one, part)] = chunk
        for future in as_completed(tasks):
            chunk = tasks[future]
            for k, box in zip(chunk, _outcome(future, [epochs[k] for k in chunk]), strict=True):
                boxes[k] = box
    except BaseException:
        for future in tasks:
            future.cancel()
        raise
    return [b for b in boxes if b is not None]


def _outcome(future: Future[list[EpochBox]], epochs: list[Epoch]) -> list[EpochBox]:
    """A finished chunk's boxes; ``failed`` epochs if its worker was lost or its executor broke."""
    try:
        return future.result()
    except UnguardedMainError:
        raise
    except (WorkerLostError, BrokenExecutor):
        return [_failed(e) for e in epochs]
