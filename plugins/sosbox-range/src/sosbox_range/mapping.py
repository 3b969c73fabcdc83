"""The Python API: map one or all beacons and get the results as dataclasses.

>>> from sosbox_range import load_measurements, load_truth, map_beacons, plaza1
>>> data = plaza1()
>>> result = map_beacons(load_measurements(data.ranges), truth=load_truth(data.beacons),
...                      outlier_fraction=0.1, error_bound=4.0)      # doctest: +SKIP
>>> [(b.id, b.size, b.contains_truth) for b in result.beacons]      # doctest: +SKIP

Each beacon is one :func:`sosbox.search` over its own measurements, started
from :func:`~sosbox_range.bounds.default_box` (or a given box).  Searches are
deterministic, so ``jobs > 1`` (one process per beacon) gives the same results.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import signal
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any, cast

import numpy as np

from sosbox.core.settings import Settings
from sosbox.engine.result import LEAF_KINDS, Cluster, SearchResult
from sosbox.errors import ConfigError, PluginError, SosboxError
from sosbox_range.bounds import check_distinct_positions, check_enough_measurements, default_box
from sosbox_range.data import BeaconData, Measurements
from sosbox_range.families import build_family, family_name, family_parameters

__all__ = [
    "METHODS",
    "BeaconResult",
    "MapOptions",
    "MappingResult",
    "check_names",
    "map_beacon",
    "map_beacons",
]

Corners = tuple[tuple[float, ...], tuple[float, ...]]
BeaconCallback = Callable[["BeaconResult"], None]

#: Settings fields whose values are names looked up in the plugin registry.
_NAMED = {"backend": "backends", "split": "splits", "fallback_split": "splits"}

#: Mapping methods: the sosbox search and the point-estimate baselines of
#: :mod:`sosbox_range.baselines` (run through :mod:`sosbox_range.methods`).
METHODS = ("sosbox", "trilat", "lm", "occgrid", "robust-lm")


@dataclass(frozen=True)
class MapOptions:
    """Everything that determines a mapping result.

    Attributes
    ----------
    settings
        The search settings (backend, split, outlier fraction, min_size, guards).
    error_bound
        ``e >= 0``: with ``e > 0`` a beacon lies at a distance in ``[r - e, r + e]``
        from the robot (bounded-error families); 0 is the reference paper's
        exact-range model.
    box
        Initial box ``(lo, hi)`` for every beacon, or None for the default box
        derived from each beacon's measurements.
    method
        One of :data:`METHODS`: ``sosbox`` (the guaranteed box search) or a
        point-estimate baseline (``robust-lm`` starts from the sosbox box).
    method_options
        Keyword arguments of the baseline function (e.g. ``{"cell": 0.25}``).
    """

    settings: Settings = field(default_factory=Settings)
    error_bound: float = 0.0
    box: Corners | None = None
    method: str = "sosbox"
    method_options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        e = self.error_bound
        if isinstance(e, bool) or not isinstance(e, int | float) or not math.isfinite(e) or e < 0:
            raise ConfigError(f"error_bound must be a finite number >= 0, got {e!r}")
        object.__setattr__(self, "error_bound", float(e))
        if self.method not in METHODS:
            raise ConfigError(f"unknown method {self.method!r}; choose from {', '.join(METHODS)}")
        object.__setattr__(self, "method_options", dict(self.method_options))
        if self.box is not None:
            from sosbox.core.box import Box

            lo, hi = self.box
            box = Box.from_bounds(lo, hi)
            object.__setattr__(self, "box", (box.lo, box.hi))

    @classmethod
    def create(
        cls,
        settings: Settings | None = None,
        error_bound: float = 0.0,
        box: Sequence[Sequence[float]] | None = None,
        method: str = "sosbox",
        method_options: Mapping[str, Any] | None = None,
        **overrides: Any,
    ) -> MapOptions:
        """Options from base settings plus :class:`~sosbox.core.settings.Settings` overrides."""
        resolved = (settings or Settings()).updated(overrides, source="map options")
        corners = None if box is None else (tuple(box[0]), tuple(box[1]))
        return cls(resolved, error_bound, corners, method, method_options or {})

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: the search settings plus ``error_bound`` and ``box``."""
        out = self.settings.to_dict()
        out["error_bound"] = self.error_bound
        out["box"] = None if self.box is None else {"lo": self.box[0], "hi": self.box[1]}
        out["method"] = self.method
        out["method_options"] = dict(self.method_options)
        return out


@dataclass(frozen=True)
class BeaconResult:
    """The mapping result of one beacon.

    ``box`` is the hull of the best cluster of the paving (None when no box is
    consistent with all but ``outliers_tolerated`` measurements); ``estimate``
    is its centre.  With a truth position, ``contains_truth`` says whether the
    box contains it and ``error`` is ``|estimate - truth|`` in metres.

    For a baseline ``method``, ``point`` is its estimate (``estimate`` returns
    it), ``box`` its region if it has one (OccGrid: the winning cell, not a
    guarantee; otherwise None, and then ``contains_truth`` is None), and
    ``details`` its diagnostics; ``initial_box`` is None.
    """

    id: str
    dim: int
    family: str
    n_measurements: int
    outliers_tolerated: int
    initial_box: Corners | None
    box: Corners | None
    outliers: int | None
    clusters: tuple[Cluster, ...]
    leaves: int
    leaf_kinds: dict[str, int]
    status: str
    message: str
    stop_reason: str
    stats: dict[str, int]
    elapsed: float
    truth: tuple[float, ...] | None = None
    search: SearchResult | None = field(default=None, repr=False, compare=False)
    method: str = "sosbox"
    point: tuple[float, ...] | None = None
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def size(self) -> float | None:
        """Area (2D) or volume (3D) of ``box``."""
        return None if self.box is None else float(np.prod(np.subtract(self.box[1], self.box[0])))

    @property
    def estimate(self) -> tuple[float, ...] | None:
        """The point estimate: a baseline's ``point``, else the centre of ``box``."""
        if self.point is not None:
            return self.point
        if self.box is None:
            return None
        return tuple((a + b) / 2 for a, b in zip(*self.box, strict=True))

    @property
    def contains_truth(self) -> bool | None:
        """Whether ``box`` contains the truth (None without a truth position)."""
        if self.truth is None or (self.box is None and self.method != "sosbox"):
            return None
        return self.box is not None and _inside(self.truth, self.box)

    @property
    def truth_cluster(self) -> int | None:
        """Index of the first cluster whose hull contains the truth, if any."""
        if self.truth is not None:
            for k, c in enumerate(self.clusters):
                if _inside(self.truth, (c.lo, c.hi)):
                    return k
        return None

    @property
    def error(self) -> float | None:
        """Distance from ``estimate`` to the truth in metres."""
        est = self.estimate
        if self.truth is None or est is None:
            return None
        return float(np.linalg.norm(np.subtract(est, self.truth)))


def _inside(point: Sequence[float], corners: Corners) -> bool:
    p = np.asarray(point, dtype=np.float64)
    return bool(np.all(p >= np.asarray(corners[0])) and np.all(p <= np.asarray(corners[1])))


@dataclass(frozen=True)
class MappingResult:
    """The results of all mapped beacons, with the options and timings.

    ``total`` is the search time summed over beacons; ``wall`` the elapsed
    wall-clock time of :func:`map_beacons` (smaller than ``total`` with jobs).
    """

    source: str
    dim: int
    options: MapOptions
    beacons: tuple[BeaconResult, ...]
    total: float
    wall: float
    jobs: int = 1

    def beacon(self, beacon_id: str) -> BeaconResult:
        """The result of ``beacon_id``."""
        for b in self.beacons:
            if b.id == str(beacon_id):
                return b
        raise KeyError(beacon_id)

    def to_dict(self, **kwargs: Any) -> dict[str, Any]:
        """The JSON result (see :func:`sosbox_range.output.to_dict`)."""
        from sosbox_range.output import to_dict

        return to_dict(self, **kwargs)


def check_names(settings: Settings, labels: Mapping[str, str] | None = None) -> None:
    """Raise ConfigError naming the option when a backend or split name is unknown."""
    from sosbox.plugins.manager import get_registry

    registry = get_registry()
    for key, table in _NAMED.items():
        value = getattr(settings, key)
        if value is None:
            continue
        try:
            getattr(registry, table).get(value)
        except PluginError as exc:
            raise ConfigError(f"{(labels or {}).get(key, key)}: {exc}") from None


#: A best cluster whose leaves fill less of its hull than this is an arc or a ring.
_RING_FILL = 0.25


def _status(result: SearchResult, budget: int, n: int) -> tuple[str, str]:
    best = result.best
    if result.stop_reason != "exhausted":
        return "unfinished", f"stopped by the {result.stop_reason} guard before min_size"
    if best is None:
        return "empty", (
            f"no box is consistent with {n - budget} of the {n} ranges: more outliers "
            "than tolerated or too small an error bound"
        )
    resolved = LEAF_KINDS.index("resolved")
    n_resolved = sum(
        bool(np.any(result.leaf_kinds[list(c.leaves)] == resolved)) for c in result.clusters
    )
    if n_resolved == 0:
        return "dead_end", "no sub-box of the best box survived: the box is above min_size"
    if n_resolved > 1:
        return "ambiguous", f"{n_resolved} separate clusters reached min_size (e.g. a mirror image)"
    filled = float(np.sum(result.leaf_sizes[list(best.leaves)])) / best.size if best.size else 1.0
    if filled < _RING_FILL:
        return "ambiguous", (
            f"the best box is mostly empty (its leaves fill {filled:.0%} of it): the consistent "
            "set is an arc or a ring, the geometry does not pin the beacon down"
        )
    return "ok", ""


def local_origin(positions: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """An origin near the box centre that moves every robot position exactly.

    Certificates are verified with a rounding margin that grows with the
    squared coordinates, so far from the origin (UTM, ECEF) almost every test
    would be undecided.  Searching in ``x - origin`` keeps the numbers small;
    ranges do not change under translation.  The origin is the centre rounded
    to a multiple of the largest ulp of the positions, and it is used only if
    ``p - origin`` is exact for every position (checked with the error-free
    TwoSum), so the searched data are the given data, moved.  Otherwise
    (data spanning many orders of magnitude) the origin is zero.
    """
    pos = np.asarray(positions, dtype=np.float64)
    unit = float(np.max(np.spacing(np.abs(pos)))) if pos.size else 0.0
    centre = (np.asarray(lo, dtype=np.float64) + np.asarray(hi, dtype=np.float64)) / 2
    if not unit > 0.0 or not np.all(np.isfinite(centre)):
        return np.zeros_like(centre)
    origin = np.round(centre / unit) * unit
    # TwoSum (Knuth): moved + error == pos + (-origin) exactly.
    moved = pos - origin
    part = moved - pos
    error = (pos - (moved - part)) + (-origin - part)
    return origin if not np.any(error) else np.zeros_like(origin)


def _shift_outward(
    lo: np.ndarray, hi: np.ndarray, origin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``[lo, hi] - origin``, rounded outward so that the moved box loses no point."""
    if not np.any(origin):
        return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return np.nextafter(lo - origin, -np.inf), np.nextafter(hi - origin, np.inf)


def map_beacon(
    beacon: BeaconData,
    options: MapOptions | None = None,
    truth: Sequence[float] | None = None,
) -> BeaconResult:
    """Search one beacon's box (or estimate it with a baseline ``options.method``).

    Raises
    ------
    DataError
        If fewer than ``dim + 1`` measurements remain after the outlier budget.
    ConfigError
        If the initial box does not have ``dim`` axes, or a setting is invalid.
    """
    import sosbox

    opts = options or MapOptions()
    if opts.method != "sosbox":
        from sosbox_range.methods import map_beacon_baseline

        return map_beacon_baseline(beacon, opts, truth)
    settings = opts.settings
    n, dim = len(beacon), beacon.dim
    budget = settings.budget(n)
    check_enough_measurements(beacon.id, n, budget, dim)
    check_distinct_positions(beacon.id, beacon.positions, dim)
    if opts.box is not None:
        if len(opts.box[0]) != dim:
            raise ConfigError(
                f"box has {len(opts.box[0])} axes but the measurements are {dim}D "
                f"({2 * dim} numbers needed)"
            )
        lo, hi = np.asarray(opts.box[0]), np.asarray(opts.box[1])
    else:
        lo, hi = default_box(beacon.positions, beacon.ranges, budget, opts.error_bound)
    name = family_name(dim, opts.error_bound)
    origin = local_origin(beacon.positions, lo, hi)
    theta = family_parameters(beacon.positions - origin, beacon.ranges, opts.error_bound)
    local_lo, local_hi = _shift_outward(lo, hi, origin)
    result = sosbox.search(build_family(name), theta, (local_lo, local_hi), settings=settings)
    if np.any(origin):
        result = result.translated(origin)
    best = result.best
    status, message = _status(result, result.outliers_tolerated, n)
    kinds = {k: int(np.sum(result.leaf_kinds == i)) for i, k in enumerate(LEAF_KINDS)}
    return BeaconResult(
        id=beacon.id,
        dim=dim,
        family=name,
        n_measurements=n,
        outliers_tolerated=result.outliers_tolerated,
        initial_box=(tuple(map(float, lo)), tuple(map(float, hi))),
        box=None if best is None else (best.lo, best.hi),
        outliers=None if best is None else best.outliers,
        clusters=tuple(result.clusters),
        leaves=result.n_leaves,
        leaf_kinds=kinds,
        status=status,
        message=message,
        stop_reason=result.stop_reason,
        stats=asdict(result.stats),
        elapsed=result.elapsed,
        truth=None if truth is None else tuple(float(v) for v in truth),
        search=result,
    )


def _truth_for(
    data: Measurements, truth: Mapping[str, Sequence[float]] | None, selected: bool
) -> dict[str, tuple[float, ...] | None]:
    from sosbox.errors import DataError

    if truth is None:
        return {b.id: None for b in data.beacons}
    if not selected:
        extra = [k for k in truth if k not in data.ids]
        if extra:
            raise DataError(
                f"truth: beacon {extra[0]!r} has no measurements in {data.source} "
                f"(measured beacons: {', '.join(data.ids)})"
            )
    missing = [b for b in data.ids if b not in truth]
    if missing:
        raise DataError(f"truth: no position for beacon {missing[0]!r}")
    for k in data.ids:
        if len(truth[k]) != data.dim:
            raise DataError(
                f"truth: beacon {k!r} has {len(truth[k])} coordinates, the data is {data.dim}D"
            )
    return {b: tuple(float(v) for v in truth[b]) for b in data.ids}


def map_beacons(
    data: Measurements,
    options: MapOptions | None = None,
    *,
    truth: Mapping[str, Sequence[float]] | None = None,
    beacons: Sequence[str] | None = None,
    jobs: int = 1,
    on_result: BeaconCallback | None = None,
    **overrides: Any,
) -> MappingResult:
    """Map every beacon (or those in ``beacons``) of ``data``.

    Parameters
    ----------
    data
        Measurements from :func:`~sosbox_range.data.load_measurements`.
    options
        Mapping options; ``overrides`` (``error_bound``, ``box``, ``method``,
        ``method_options`` or any Settings field such as ``outlier_fraction``)
        are applied on top.
    truth
        Beacon id -> true position, to evaluate the boxes.
    beacons
        Ids to map, in this order (default: all, in file order).
    jobs
        Beacons searched in parallel processes (same results as ``jobs=1``),
        one process per beacon.  A beacon whose process dies (the
        out-of-memory killer) gets ``status="failed"``; the others are kept.
    on_result
        Called with each beacon's result as it completes (for progress bars).
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"jobs must be a positive integer, got {jobs!r}")
    opts = options or MapOptions()
    if overrides:
        error_bound = overrides.pop("error_bound", opts.error_bound)
        box = overrides.pop("box", opts.box)
        method = overrides.pop("method", opts.method)
        method_options = overrides.pop("method_options", opts.method_options)
        opts = MapOptions.create(
            opts.settings, error_bound, box, method, method_options, **overrides
        )
    check_names(opts.settings)
    chosen = data.select(beacons)
    truths = _truth_for(chosen, truth, selected=beacons is not None)
    for b in chosen.beacons:  # fail on bad input before any search runs
        check_enough_measurements(b.id, len(b), opts.settings.budget(len(b)), b.dim)
        check_distinct_positions(b.id, b.positions, b.dim)
    started = time.perf_counter()
    if jobs == 1 or len(chosen.beacons) == 1:
        done = []
        for b in chosen.beacons:
            done.append(map_beacon(b, opts, truths[b.id]))
            if on_result is not None:
                on_result(done[-1])
    else:
        done = _map_parallel(chosen.beacons, opts, truths, jobs, on_result)
    return MappingResult(
        source=data.source,
        dim=data.dim,
        options=opts,
        beacons=tuple(done),
        total=sum(r.elapsed for r in done),
        wall=time.perf_counter() - started,
        jobs=jobs,
    )


def _map_parallel(
    beacons: Sequence[BeaconData],
    options: MapOptions,
    truths: Mapping[str, tuple[float, ...] | None],
    jobs: int,
    on_result: BeaconCallback | None,
) -> list[BeaconResult]:
    """Map each beacon in a process of its own, at most ``jobs`` at a time, in order.

    A process of its own per beacon: a killed one costs only its beacon, and
    is named.  On any exception (an interrupt included) the running processes
    are stopped before it propagates.
    """
    ctx = multiprocessing.get_context()
    todo = list(enumerate(beacons))[::-1]
    running: dict[Connection, tuple[int, BaseProcess]] = {}
    results: list[BeaconResult | None] = [None] * len(beacons)
    try:
        while todo or running:
            while todo and len(running) < jobs:
                k, b = todo.pop()
                receiver, sender = ctx.Pipe(duplex=False)
                child = ctx.Process(
                    target=_worker, args=(sender, b, options, truths[b.id]), daemon=True
                )
                try:
                    child.start()
                except OSError as exc:
                    receiver.close()
                    raise SosboxError(f"cannot start a worker process ({exc})") from None
                finally:
                    sender.close()
                running[receiver] = (k, child)
            for ready in wait(list(running)):
                conn = cast(Connection, ready)
                k, proc = running.pop(conn)
                res = _collect(conn, proc, beacons[k], options)
                results[k] = res
                if on_result is not None:
                    on_result(res)
    except BaseException:
        _stop(running)
        raise
    return [r for r in results if r is not None]


def _worker(
    conn: Connection, beacon: BeaconData, options: MapOptions, truth: tuple[float, ...] | None
) -> None:
    """In the child process: map ``beacon``, send ``(True, result)`` or ``(False, error)``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    payload: tuple[bool, Any]
    try:
        payload = (True, map_beacon(beacon, options, truth))
    except Exception as exc:
        payload = (False, exc)
    try:
        conn.send(payload)
    except Exception as exc:  # an unpicklable result or exception (nothing was sent)
        error = SosboxError(f"beacon {beacon.id!r}: cannot send the result back ({exc})")
        with contextlib.suppress(Exception):
            conn.send((False, error))
    finally:
        conn.close()


def _collect(
    conn: Connection, proc: BaseProcess, beacon: BeaconData, options: MapOptions
) -> BeaconResult:
    """The result a finished child sent; a ``failed`` result if it died first."""
    try:
        ok, value = conn.recv()
    except (EOFError, OSError):
        ok, value = None, None
    finally:
        conn.close()
    proc.join()
    if ok is None:
        return _failed(beacon, options, _death(proc.exitcode))
    if not ok:
        raise value
    return cast(BeaconResult, value)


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


def _failed(beacon: BeaconData, options: MapOptions, how: str) -> BeaconResult:
    """The result of a beacon whose worker process died: no box, ``status="failed"``."""
    method = options.method
    return BeaconResult(
        id=beacon.id,
        dim=beacon.dim,
        family=method if method != "sosbox" else family_name(beacon.dim, options.error_bound),
        n_measurements=len(beacon),
        outliers_tolerated=options.settings.budget(len(beacon)),
        initial_box=None,
        box=None,
        outliers=None,
        clusters=(),
        leaves=0,
        leaf_kinds={},
        status="failed",
        message=f"the worker process mapping this beacon {how}; no result",
        stop_reason="none",
        stats={},
        elapsed=0.0,
        method=method,
    )


def _stop(running: Mapping[Connection, tuple[int, BaseProcess]]) -> None:
    """Terminate and reap the running children."""
    for _, proc in running.values():
        proc.terminate()
    for conn, (_, proc) in running.items():
        proc.join()
        conn.close()
