"""The Python API: map one or all beacons and get the results as dataclasses.

>>> from sosbox_range import load_measurements, load_truth, map_beacons, plaza1
>>> data = plaza1()
>>> result = map_beacons(load_measurements(data.ranges), truth=load_truth(data.beacons),
...                      outlier_fraction=0.1, error_bound=4.0)      # doctest: +SKIP
>>> [(b.id, b.size, b.contains_truth) for b in result.beacons]      # doctest: +SKIP

Each beacon is one :func:`sosbox.search` over its own measurements with the
:class:`~sosbox_range.models.range_models.RangeModel` of the options, started from the
model's default box (or a given box); a baseline ``method`` is run by its
:class:`~sosbox_range.estimators.registry.Estimator` instead.  Searches are
deterministic, so mapping the beacons in parallel (``jobs > 1``: worker
processes, or any ``executor``) gives the same results.

A beacon whose task raises gets ``status="error"`` with the message, and the
others are mapped (``fail_fast=True`` stops at the first instead).  With
``jobs > 1`` a script must call :func:`map_beacons` under ``if __name__ ==
"__main__":``, since the worker processes import the main module::

    if __name__ == "__main__":
        result = map_beacons(data, jobs=2)
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import BrokenExecutor, Executor, Future, as_completed
from functools import partial
from typing import TYPE_CHECKING, Any

from sosbox.plugin_api import ConfigError, SosboxError
from sosbox_range.estimators.registry import EstimateResult
from sosbox_range.io.measurements import BeaconData, Measurements
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.plan import MapPlan, plan_mapping
from sosbox_range.mapping.results import (
    BeaconCallback,
    BeaconOutcome,
    BeaconResult,
    LevelCallback,
    MappingResult,
    summary,
)
from sosbox_range.mapping.search import map_checked
from sosbox_range.mapping.status import BeaconStatus
from sosbox_range.parallel.workers import (
    ProcessPerTask,
    UnguardedMainError,
    WorkerError,
    WorkerLostError,
    exit_if_bootstrapping,
    in_daemon,
    resolve_jobs,
)

if TYPE_CHECKING:
    from sosbox.plugin_api import ProgressCallback

__all__ = ["BeaconError", "map_beacons", "run_plan"]


class BeaconError(SosboxError):
    """One beacon's task raised a SosboxError and the mapping stopped (``fail_fast``)."""

    def __init__(self, beacon: str, error: BaseException) -> None:
        text, prefix = str(error), f"beacon {beacon!r}: "
        super().__init__(text if text.startswith(prefix) else prefix + text)
        self.beacon = beacon


def map_beacons(
    data: Measurements,
    options: MapOptions | None = None,
    *,
    truth: Mapping[str, Sequence[float]] | None = None,
    beacons: Sequence[str] | None = None,
    jobs: int = 1,
    executor: Executor | None = None,
    on_result: BeaconCallback | None = None,
    keep_search: bool | None = None,
    on_level: LevelCallback | None = None,
    fail_fast: bool = False,
    **overrides: Any,
) -> MappingResult:
    """Map every beacon (or those in ``beacons``) of ``data``.

    Parameters
    ----------
    data
        Measurements from :func:`~sosbox_range.io.measurements.load_measurements`.
    options
        Mapping options; ``overrides`` (``error_bound``, ``model``, ``box``,
        ``method``, ``method_options`` or any Settings field such as
        ``outlier_fraction``) are applied on top.
    truth
        Beacon id -> true position, to evaluate the boxes.
    beacons
        Ids to map, in this order (default: all, in file order).
    jobs
        Beacons mapped in parallel processes (same results as ``jobs=1``; 0:
        as many as the cores this process may use), each beacon in a worker
        process of its own, which then takes the next
        (:class:`~sosbox_range.parallel.workers.ProcessPerTask`).
        A beacon whose process dies (the out-of-memory killer) gets
        ``status="failed"``; the others are kept.  The processes are started
        by forkserver (spawn where there is none, see
        :func:`~sosbox_range.parallel.workers.pool_context`): a script calls this under
        ``if __name__ == "__main__":``, or the mapping stops with
        :class:`~sosbox_range.parallel.workers.UnguardedMainError`.  In a daemonic
        process (a Dask task), which may not start processes, the beacons are
        mapped in this process with a RuntimeWarning.
    executor
        Any :class:`concurrent.futures.Executor` (a process or thread pool,
        dask's ``Client.get_executor()``) to map the beacons with instead, one
        task per beacon; it is not shut down.  A beacon whose task is lost with
        a broken executor gets ``status="failed"``.
    on_result
        Called with each beacon's result as it completes (for progress bars).
    keep_search
        Keep each beacon's :class:`~sosbox.engine.result.SearchResult` (its
        leaves, and the explored boxes a figure draws) in its result.  By
        default it is kept when the beacons are mapped in this process, and
        dropped by workers (``jobs > 1`` or an ``executor``), which send back
        only the :func:`summary` (box, clusters, counts, timing): about 1 kB
        per Plaza1 beacon instead of 40-90 kB.
    on_level
        Called as ``on_level(beacon_id, report)`` after each level of each
        search (a :class:`~sosbox.engine.progress.LevelReport`), for beacons
        mapped in this process only: a worker's searches report nothing.

    fail_fast
        Stop at the first beacon whose task raises: the queued tasks are
        cancelled and the error propagates (a SosboxError as a
        :class:`BeaconError` naming the beacon).  By default such a beacon
        gets ``status="error"`` with the message and the others are mapped.

    Raises
    ------
    ConfigError, DataError
        Before any search, for invalid options or a beacon with too few
        measurements (or positions that are not distinct) for its budget.
    """
    plan = plan_mapping(data, _with_overrides(options, overrides), truth, beacons)
    return run_plan(
        plan,
        jobs=resolve_jobs(jobs),
        executor=executor,
        on_result=on_result,
        keep_search=keep_search,
        on_level=on_level,
        fail_fast=fail_fast,
        stacklevel=3,
    )


def _with_overrides(options: MapOptions | None, overrides: dict[str, Any]) -> MapOptions:
    """``options`` (the defaults if None) with the :func:`map_beacons` overrides applied."""
    opts = options or MapOptions()
    if not overrides:
        return opts
    model = overrides.pop("model", None)
    error_bound = overrides.pop("error_bound", None)
    if model is None and error_bound is None:
        model = opts.model
    return MapOptions.create(
        opts.settings,
        error_bound or 0.0,
        overrides.pop("box", opts.box),
        overrides.pop("method", opts.method),
        overrides.pop("method_options", opts.method_options),
        model=model,
        range_scale=overrides.pop("range_scale", opts.range_scale),
        auto_outliers=overrides.pop("auto_outliers", opts.auto_outliers),
        **overrides,
    )


def run_plan(
    plan: MapPlan,
    *,
    jobs: int = 1,
    executor: Executor | None = None,
    on_result: BeaconCallback | None = None,
    keep_search: bool | None = None,
    on_level: LevelCallback | None = None,
    fail_fast: bool = False,
    stacklevel: int = 2,
) -> MappingResult:
    """Map the beacons of a checked ``plan``: :func:`map_beacons` after its checks.

    ``jobs`` is a number of processes (>= 1, resolved); ``stacklevel`` that of
    the RuntimeWarning of a daemonic process (the caller's frame).
    """
    started = time.perf_counter()
    n = len(plan.data.beacons)
    in_process = executor is None and (jobs == 1 or n == 1)
    keep = in_process if keep_search is None else bool(keep_search)
    if not in_process and executor is None:
        in_process = _cannot_start_processes(jobs, stacklevel + 1)
    if executor is not None:
        done = _run(executor, plan, on_result, keep, fail_fast)
    elif in_process:
        done = _run_here(plan, on_result, keep, fail_fast, on_level)
    else:
        done = _run_in_pool(jobs, plan, on_result, keep, fail_fast)
    return MappingResult(
        source=plan.source,
        dim=plan.dim,
        options=plan.options,
        beacons=tuple(done),
        total=sum(r.elapsed for r in done),
        wall=time.perf_counter() - started,
        jobs=jobs,
    )


def _cannot_start_processes(jobs: int, stacklevel: int) -> bool:
    """Whether this (daemonic) process may not start workers; stop a bootstrapping child."""
    exit_if_bootstrapping()
    if not in_daemon():
        return False
    warnings.warn(
        f"jobs={jobs} in a daemonic process (e.g. a Dask task), which may not "
        "start processes: the beacons are mapped one after another in this process",
        RuntimeWarning,
        stacklevel=stacklevel + 1,
    )
    return True


def _run_here(
    plan: MapPlan,
    on_result: BeaconCallback | None,
    keep_search: bool,
    fail_fast: bool,
    on_level: LevelCallback | None,
) -> list[BeaconOutcome]:
    """Map the beacons one after another in this process."""
    done: list[BeaconOutcome] = []
    for b in plan.data.beacons:
        progress = None if on_level is None else partial(on_level, b.id)
        done.append(
            _in_process(b, plan.options, plan.truths[b.id], keep_search, fail_fast, progress)
        )
        if on_result is not None:
            on_result(done[-1])
    return done


def _run_in_pool(
    jobs: int,
    plan: MapPlan,
    on_result: BeaconCallback | None,
    keep_search: bool,
    fail_fast: bool,
) -> list[BeaconOutcome]:
    """Map the beacons in ``jobs`` worker processes, a process per beacon."""
    pool = ProcessPerTask(jobs)
    try:
        done = _run(pool, plan, on_result, keep_search, fail_fast)
    except BaseException:
        pool.stop()
        raise
    pool.shutdown()
    return done


def _run(
    executor: Executor,
    plan: MapPlan,
    on_result: BeaconCallback | None,
    keep_search: bool,
    fail_fast: bool = False,
) -> list[BeaconOutcome]:
    """Map each beacon as a task of ``executor``; results in beacon order.

    ``on_result`` sees them as they complete.  On any exception (an interrupt,
    or a task's error with ``fail_fast``) the tasks not started yet are
    cancelled before it propagates.
    """
    beacons, options = plan.data.beacons, plan.options
    tasks: dict[Future[BeaconOutcome], int] = {}
    try:
        for k, b in enumerate(beacons):
            tasks[executor.submit(_map_task, b, options, plan.truths[b.id], keep_search)] = k
        results: list[BeaconOutcome | None] = [None] * len(beacons)
        for future in as_completed(tasks):
            k = tasks[future]
            results[k] = res = _outcome(future, beacons[k], options, fail_fast)
            if on_result is not None:
                on_result(res)
    except BaseException:
        for future in tasks:
            future.cancel()
        raise
    return [r for r in results if r is not None]


def _map_task(
    beacon: BeaconData,
    options: MapOptions,
    truth: Sequence[float] | None,
    keep_search: bool,
    progress: ProgressCallback | None = None,
) -> BeaconOutcome:
    """One beacon's task: :func:`map_checked`, then :func:`summary` unless ``keep_search``.

    ``progress`` is given in this process only; a worker's task calls
    :func:`map_checked` with three arguments.
    """
    if progress is None:
        result = map_checked(beacon, options, truth)
    else:
        result = map_checked(beacon, options, truth, progress)
    return result if keep_search else summary(result)


def _in_process(
    beacon: BeaconData,
    options: MapOptions,
    truth: Sequence[float] | None,
    keep_search: bool,
    fail_fast: bool,
    progress: ProgressCallback | None = None,
) -> BeaconOutcome:
    """:func:`_map_task` in this process, an ``error`` result if it raises (see :func:`_error`)."""
    try:
        return _map_task(beacon, options, truth, keep_search, progress)
    except Exception as exc:
        return _error(beacon, options, exc, fail_fast)


def _outcome(
    future: Future[BeaconOutcome], beacon: BeaconData, options: MapOptions, fail_fast: bool = False
) -> BeaconOutcome:
    """The result of a finished task: ``failed`` if its worker was lost, ``error`` if it raised."""
    try:
        return future.result()
    except UnguardedMainError:
        raise
    except WorkerLostError as exc:
        how = f"the worker process mapping this beacon {exc.how}; no result"
        return _failed(beacon, options, how)
    except BrokenExecutor as exc:
        how = f"the executor mapping this beacon broke ({exc}); no result"
        return _failed(beacon, options, how)
    except WorkerError as exc:
        raise SosboxError(f"beacon {beacon.id!r}: {exc}") from None
    except Exception as exc:
        return _error(beacon, options, exc, fail_fast)


def _error(
    beacon: BeaconData, options: MapOptions, exc: Exception, fail_fast: bool
) -> BeaconOutcome:
    """The ``error`` result of a beacon whose task raised ``exc``; with ``fail_fast``, raise.

    A ConfigError (a setting, shared by every beacon) is raised again at
    once.  A SosboxError's message is the user's (bad data, a setting the beacon
    cannot use), without a leading ``beacon 'ID': `` (the result names the
    beacon); any other exception is named by its type.  Under
    ``fail_fast`` a SosboxError is raised again as a :class:`BeaconError`, any
    other exception as it is.
    """
    if isinstance(exc, ConfigError):  # a setting, every beacon's: the run stops
        raise exc
    if fail_fast:
        if isinstance(exc, SosboxError):
            raise BeaconError(beacon.id, exc) from exc
        raise exc
    if isinstance(exc, SosboxError):
        text = str(exc).removeprefix(f"beacon {beacon.id!r}: ")
    else:
        text = f"{type(exc).__name__}: {exc}"
    return _failed(beacon, options, text, BeaconStatus.ERROR)


def _failed(
    beacon: BeaconData,
    options: MapOptions,
    message: str,
    status: BeaconStatus = BeaconStatus.FAILED,
) -> BeaconOutcome:
    """A beacon without a search result: no box, ``status`` ``failed`` or ``error``."""
    budget = options.settings.budget(len(beacon))
    if options.method != "sosbox":
        return EstimateResult(
            id=beacon.id,
            dim=beacon.dim,
            method=options.method,
            n_measurements=len(beacon),
            point=None,
            box=None,
            status=status,
            message=message,
            elapsed=0.0,
            outliers_tolerated=budget,
        )
    return BeaconResult(
        id=beacon.id,
        dim=beacon.dim,
        family=options.model.family(beacon.dim),
        n_measurements=len(beacon),
        outliers_tolerated=budget,
        initial_box=None,
        box=None,
        outliers=None,
        clusters=(),
        leaves=0,
        leaf_kinds={},
        status=status,
        message=message,
        stop_reason="none",
        stats={},
        elapsed=0.0,
    )
