"""The executors ``sosbox map`` maps beacons with: the built-in pool or a Dask cluster.

``process`` (the default) is :class:`~sosbox_range.parallel.workers.ProcessPerTask`,
which :func:`~sosbox_range.mapping.batch.map_beacons` starts itself from ``jobs``.
``dask`` runs one task per beacon on a `dask.distributed
<https://distributed.dask.org>`_ cluster through ``Client.get_executor()``:
a :class:`~distributed.LocalCluster` of worker processes with one thread each
(as many as ``workers``, else one per usable core) started and closed here,
or an existing cluster's scheduler at ``scheduler``.  Dask is imported only
here and only when used (``pip install "sosbox[dask]"``).

Dask workers load the plugins installed in their environment; plugins
registered at run time in the client process do not reach them.  The tasks
are pickled by Dask (cloudpickle), the results with the standard library.

A scheduler address is first asked who it is (Dask's ``identity`` call, in
an event loop of its own that is abandoned after ``connect_timeout``
seconds): an address that is no Dask address, where nothing answers, or
where something other than a Dask scheduler answers is one
:class:`ExecutorError` (Dask's own client waits for ever on an HTTP server).
A LocalCluster that does not start (a worker dies while starting) is one
:class:`ExecutorError` too.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any, NamedTuple, cast

from sosbox.plugin_api import ConfigError, SosboxError

__all__ = [
    "CONNECT_TIMEOUT",
    "EXECUTORS",
    "ExecutorError",
    "ExecutorKind",
    "StartedExecutor",
    "check_executor",
    "executor_help",
    "open_executor",
    "start_executor",
]

#: Seconds to reach a Dask scheduler and hear it answer (``--connect-timeout``).
CONNECT_TIMEOUT = 10.0
_INSTALL = 'Dask is not installed: pip install "sosbox[dask]"'


def check_executor(name: Any, scheduler: Any, where: str = "--executor") -> tuple[str, str | None]:
    """``(name, scheduler)`` checked: a name of :data:`EXECUTORS`; a scheduler only if it takes one.

    Raises
    ------
    ConfigError
        An unknown name, a scheduler that is not a string, or a scheduler
        for an executor that takes none (process).
    """
    if name not in EXECUTORS:
        raise ConfigError(f"{where}: unknown executor {name!r}; choose from {', '.join(EXECUTORS)}")
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler:
            raise ConfigError(
                f"--scheduler: expected an address such as tcp://host:8786, got {scheduler!r}"
            )
        if not EXECUTORS[name].scheduler:
            users = " or ".join(n for n, e in EXECUTORS.items() if e.scheduler)
            raise ConfigError(f"--scheduler: a scheduler address needs --executor {users}")
    return name, scheduler


class ExecutorError(SosboxError):
    """No Dask scheduler answers at the address given, or the LocalCluster does not start."""


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ConfigError(f"--executor dask: {_INSTALL}") from None
    return distributed


class StartedExecutor(NamedTuple):
    """What :func:`start_executor` started: the executor, how to close it, its workers.

    ``executor`` is None for the built-in pool (``map_beacons`` builds it from
    ``jobs``); ``workers`` is then None too, else the cluster's worker count at
    the start (what the result reports as its ``jobs``).
    """

    executor: Executor | None
    close: Callable[[], None]
    workers: int | None


def start_executor(
    name: str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout: float = CONNECT_TIMEOUT,
) -> StartedExecutor:
    """The executor ``name`` (None: the built-in pool), the function that closes it, its workers.

    Parameters
    ----------
    name
        A name of :data:`EXECUTORS` (``process``, ``dask``).
    workers
        Dask: the LocalCluster's worker processes (default:
        :func:`~sosbox_range.parallel.workers.usable_cores`).
    scheduler
        Dask: the address of a running scheduler, used instead of a LocalCluster
        (closing disconnects; the cluster keeps running).
    connect_timeout
        Dask: seconds to reach the scheduler and hear it answer as one.

    Raises
    ------
    ConfigError
        Dask is not installed, or ``scheduler`` is not an address Dask can use.
    ExecutorError
        No Dask scheduler answers at ``scheduler`` within ``connect_timeout``,
        or the LocalCluster does not start.
    """
    check_executor(name, scheduler)
    return EXECUTORS[name].start(workers, scheduler, connect_timeout)


def _start_process(
    workers: int | None, scheduler: str | None, connect_timeout: float
) -> StartedExecutor:
    """The built-in pool: nothing to start, ``map_beacons`` builds it from ``jobs``."""
    return StartedExecutor(None, _nothing, None)


def _start_dask(
    workers: int | None, scheduler: str | None, connect_timeout: float
) -> StartedExecutor:
    """A Dask client of the cluster at ``scheduler``, or of a LocalCluster started here."""
    distributed = _distributed()
    if scheduler is not None:
        _ask_identity(distributed, scheduler, connect_timeout)
        try:
            client = distributed.Client(scheduler, timeout=connect_timeout)
            count = len(client.scheduler_info().get("workers", {}))
        except Exception as exc:
            raise ExecutorError(f"--scheduler: cannot connect to {scheduler} ({exc})") from None
        return StartedExecutor(client.get_executor(), client.close, count)
    from sosbox_range.parallel.workers import usable_cores

    count = workers or usable_cores()
    stack = contextlib.ExitStack()  # closed in reverse: client, cluster, configuration
    try:
        stack.enter_context(_worker_environ())
        cluster = stack.enter_context(
            _local_cluster(distributed, count, START_FACTOR * connect_timeout)
        )
        client = stack.enter_context(distributed.Client(cluster, timeout=connect_timeout))
    except ExecutorError:
        stack.close()
        raise
    except Exception as exc:
        stack.close()
        cause = "" if exc.__cause__ is None else f" ({exc.__cause__})"
        raise ExecutorError(
            f"--executor dask: the LocalCluster of {count} workers did not start: {exc}{cause}"
        ) from None
    except BaseException:
        stack.close()
        raise
    return StartedExecutor(client.get_executor(), stack.close, count)


#: A LocalCluster gets this many times ``connect_timeout`` to start its workers.
START_FACTOR = 3


def _local_cluster(distributed: Any, count: int, limit: float) -> Any:
    """A LocalCluster of ``count`` one-thread worker processes, started within ``limit`` seconds.

    Some Dask versions (2024.1) restart a worker that dies while starting for
    ever, so the start runs in a daemon thread that is abandoned at the limit.

    Raises
    ------
    ExecutorError
        The cluster did not start within ``limit`` seconds.
    """
    started: dict[str, Any] = {}

    def start() -> None:
        try:
            started["cluster"] = distributed.LocalCluster(
                n_workers=count,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                scheduler_kwargs={"dashboard_address": ":0"},  # its HTTP routes on a free port
                silence_logs=logging.CRITICAL,
            )
        except BaseException as exc:  # handed to the caller's thread
            started["error"] = exc

    thread = threading.Thread(target=start, name="sosbox-dask-start", daemon=True)
    thread.start()
    thread.join(limit)
    if thread.is_alive():
        _stop_restarting(distributed)
        raise ExecutorError(
            f"--executor dask: the LocalCluster of {count} workers did not start within "
            f"{limit:g} s ({START_FACTOR} x --connect-timeout): a worker may die while starting"
        )
    if "error" in started:
        raise started["error"]
    return started["cluster"]


def _stop_restarting(distributed: Any) -> None:
    """Stop the nannies of an abandoned start from restarting workers; end their processes."""
    closing = distributed.core.Status.closing
    for nanny in list(distributed.Nanny._instances):
        nanny.status = closing  # a nanny that is closing restarts no worker
    for child in multiprocessing.active_children():
        child.terminate()
        child.join(1.0)


def _ask_identity(distributed: Any, address: str, timeout: float) -> None:
    """Return if a Dask scheduler at ``address`` says who it is within ``timeout`` seconds.

    Raises
    ------
    ConfigError
        ``address`` is not an address Dask can connect to.
    ExecutorError
        Nothing answers in time, or what answers is not a Dask scheduler.
    """
    import asyncio

    try:
        scheme, location = distributed.comm.parse_address(address)
        distributed.comm.registry.get_backend(scheme)
        if scheme in ("tcp", "tls"):
            distributed.comm.parse_host_port(location)
    except ValueError as exc:
        raise ConfigError(
            f"--scheduler: {address!r} is not a scheduler address ({exc}); "
            "expected e.g. tcp://host:8786"
        ) from None
    args = distributed.Security().get_connection_args("client")

    async def ask() -> Any:
        # Dask's connect gives up at its deadline; its handshake and reads have none.
        comm = await distributed.comm.connect(address, timeout=0.8 * timeout, **args)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        answer = asyncio.run(asyncio.wait_for(ask(), timeout))
    except TimeoutError:
        raise ExecutorError(
            f"--scheduler: no Dask scheduler answered at {address} within {timeout:g} s "
            "(--connect-timeout)"
        ) from None
    except OSError as exc:
        raise ExecutorError(
            f"--scheduler: cannot reach {address} within {timeout:g} s ({_innermost(exc)})"
        ) from None
    except TypeError as exc:  # the connection's own arguments: tls:// without TLS settings
        raise ExecutorError(f"--scheduler: cannot connect to {address} ({exc})") from None
    except Exception as exc:  # e.g. bytes of another protocol read as Dask's frames
        answer = exc
    if not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        what = _innermost(answer) if isinstance(answer, Exception) else repr(answer)
        raise ExecutorError(
            f"--scheduler: what answers at {address} is not a Dask scheduler ({what[:100]})"
        )


def _innermost(exc: BaseException) -> str:
    """``Type: message`` of the exception that caused ``exc`` in the first place."""
    while (inner := exc.__cause__ or exc.__context__) is not None:
        if not isinstance(inner, Exception):  # the cancellation of a timed-out try
            break
        exc = inner
    return f"{type(exc).__name__}: {exc}".rstrip(": ")


@contextlib.contextmanager
def open_executor(
    name: str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout: float = CONNECT_TIMEOUT,
) -> Iterator[Executor | None]:
    """:func:`start_executor` for the duration of a ``with`` block, closed at its end."""
    executor, close, _ = start_executor(
        name, workers=workers, scheduler=scheduler, connect_timeout=connect_timeout
    )
    try:
        yield executor
    finally:
        close()


def _worker_environ() -> contextlib.AbstractContextManager[Any]:
    """Dask's configuration for our LocalCluster: its workers without ``MALLOC_TRIM_THRESHOLD_``.

    Dask's nannies start workers with ``MALLOC_TRIM_THRESHOLD_=65536`` so that
    glibc returns freed memory to the system at once; a search allocates and
    frees many arrays of that size per level, and with that setting it ran
    about 1.5x slower in a worker than in this process (measured on the
    synthetic beacons of ``benchmarks/bench_scale_out.py``).  The other
    variables Dask sets (one BLAS/OpenMP thread per worker) are kept.  The
    setting holds while the cluster runs, so restarted workers get it too.
    """
    import dask

    key = "distributed.nanny.pre-spawn-environ"
    environ = {k: v for k, v in dask.config.get(key, {}).items() if k != "MALLOC_TRIM_THRESHOLD_"}
    return cast(contextlib.AbstractContextManager[Any], dask.config.set({key: environ}))


def _nothing() -> None:
    """Close the built-in pool's stand-in: map_beacons closes its own pool."""


#: ``(workers, scheduler, connect_timeout) -> StartedExecutor``.
Start = Callable[[int | None, str | None, float], StartedExecutor]


@dataclass(frozen=True)
class ExecutorKind:
    """An ``--executor`` choice.

    Attributes
    ----------
    name
        The ``--executor`` choice.
    help
        What it runs the beacons on (``--executor`` help; the default's in parentheses).
    start
        Starts it (see :func:`start_executor`).
    scheduler
        Whether it takes ``--scheduler``.
    """

    name: str
    help: str
    start: Start
    scheduler: bool = False


#: ``process``: the built-in pool of :mod:`sosbox_range.parallel.workers`.
PROCESS = ExecutorKind("process", "--jobs processes on this machine", _start_process)
#: ``dask``: a Dask LocalCluster, or the cluster of a scheduler.
DASK = ExecutorKind(
    "dask",
    "a Dask LocalCluster of --jobs workers (default: one per core), or the cluster of --scheduler",
    _start_dask,
    scheduler=True,
)
#: Executor name -> its record, the default first (``--executor`` choices, in this order).
EXECUTORS: dict[str, ExecutorKind] = {e.name: e for e in (PROCESS, DASK)}


def executor_help() -> str:
    """The ``--executor`` help: every choice with its help, the default first."""
    first, *rest = EXECUTORS.values()
    parts = [f"{first.name} (default: {first.help})", *(f"{e.name}: {e.help}" for e in rest)]
    return parts[0] if not rest else f"{', '.join(parts[:-1])} or {parts[-1]}"
