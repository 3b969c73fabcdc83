"""The point-estimate baselines behind the mapping API (``method=`` / ``--method``).

:func:`sosbox_range.mapping.map_beacon` hands every method other than
``sosbox`` to :func:`map_beacon_baseline`, which runs the matching function of
:mod:`sosbox_range.baselines` on the same beacon data and returns the same
:class:`~sosbox_range.mapping.BeaconResult`: ``estimate`` is the method's point
estimate, ``box`` its region where it has one (OccGrid: the winning cell; a
vote count, not a guarantee), and ``details`` the method's diagnostics.

``robust-lm`` starts the robust fit from ``method_options["x0"]`` when given;
otherwise it first runs the sosbox search with the same options and starts
from the centre of its box (the reference paper's closing suggestion), or
from Trilat when there is no box, and says which in ``details["start"]``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from sosbox_range.baselines import BASELINES, BaselineEstimate, trilaterate
from sosbox_range.data import BeaconData
from sosbox_range.mapping import BeaconResult, MapOptions, map_beacon

__all__ = ["map_beacon_baseline"]


def map_beacon_baseline(
    beacon: BeaconData, options: MapOptions, truth: Sequence[float] | None = None
) -> BeaconResult:
    """Estimate one beacon with ``options.method`` (anything but ``sosbox``).

    ``options.method_options`` are passed to the baseline function as keyword
    arguments (e.g. ``{"cell": 0.25}`` for ``occgrid``, ``{"loss": "huber"}``
    for ``robust-lm``).  A method that cannot produce an estimate (OccGrid
    without a single intersecting pair) gives ``status = "empty"``.
    """
    method = options.method
    kwargs: dict[str, Any] = dict(options.method_options)
    started = time.perf_counter()
    details: dict[str, Any] = {}
    budget = 0
    if method == "robust-lm" and "x0" in kwargs:
        details["start"] = "given"
    elif method == "robust-lm":
        first = map_beacon(beacon, replace(options, method="sosbox", method_options={}), truth)
        budget = first.outliers_tolerated
        if first.estimate is not None:
            x0, origin = np.asarray(first.estimate), "sosbox box centre"
        else:
            x0, origin = trilaterate(beacon.positions, beacon.ranges).estimate, "trilat"
        details.update(
            start=origin,
            start_box=None if first.box is None else {"lo": first.box[0], "hi": first.box[1]},
            start_status=first.status,
        )
        kwargs.setdefault("x0", x0)
    est: BaselineEstimate | None
    try:
        est = BASELINES[method](beacon.positions, beacon.ranges, **kwargs)
        status, message = "ok", ""
    except ValueError as exc:
        est, status, message = None, "empty", str(exc)
    if est is not None:
        details.update(est.info)
        if details.get("success") is False:
            status, message = "not_converged", f"solver status {details.get('status')}"
    box = None
    if est is not None and est.box is not None:
        box = (tuple(map(float, est.box[0])), tuple(map(float, est.box[1])))
    return BeaconResult(
        id=beacon.id,
        dim=beacon.dim,
        family=method,
        n_measurements=len(beacon),
        outliers_tolerated=budget,
        initial_box=None,
        box=box,
        outliers=None,
        clusters=(),
        leaves=0,
        leaf_kinds={},
        status=status,
        message=message,
        stop_reason="none",
        stats={},
        elapsed=time.perf_counter() - started,
        truth=None if truth is None else tuple(float(v) for v in truth),
        method=method,
        point=None if est is None else tuple(float(v) for v in est.estimate),
        details=_jsonable(details),
    )


def _jsonable(value: Any) -> Any:
    """``value`` with numpy scalars/arrays and tuples turned into JSON types."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
