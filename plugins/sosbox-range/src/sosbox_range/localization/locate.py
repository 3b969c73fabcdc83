"""``locate``: a certified box per epoch for a robot ranging to known beacons, then the tube.

Each epoch's box (:func:`~sosbox_range.localization.epoch_search.search_epoch`)
holds every position that violates at most the epoch's budget of its window's
ranges, with the band ``E`` plus each range's motion and anchor slack; the
tube contraction (:func:`~sosbox_range.localization.tube.contract_tube`)
then intersects neighbouring boxes.  The guarantee: if at an epoch the true
position violates at most the budget (with the stated band, scale interval
and motion bound), the true position is in that epoch's box; the contraction
keeps it there as long as the neighbours' assumptions hold too.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import Settings
from sosbox_range.localization.epoch_search import EpochBox, search_epoch
from sosbox_range.localization.epochs import (
    Anchor,
    Epoch,
    anchored_ranges,
    epoch_times,
    epochs_of,
)
from sosbox_range.localization.estimate import estimate_in_box
from sosbox_range.localization.motion import MotionBound, OdometryBound
from sosbox_range.localization.smoother import smooth_path
from sosbox_range.localization.tube import contract_tube
from sosbox_range.models.range_models import BoundedError

__all__ = ["EpochResult", "LocateOptions", "LocateResult", "locate"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LocateOptions:
    """The settings of a localization run.

    ``model`` holds the band ``E``; ``window`` the half-width (s) of an
    epoch's window; ``every`` the epoch step (None: every range time);
    ``auto_k`` the K of the data-chosen budget (None:
    ``settings.outlier_fraction``); ``smooth`` the tube contraction;
    ``scale`` the interval of the range scale ``s`` (None: ``s = 1``; a
    known scale ``S`` is ``(S, S)``), folded into each range's slack.
    """

    model: BoundedError = field(default_factory=lambda: BoundedError(0.5))
    settings: Settings = field(default_factory=lambda: Settings(min_size=0.1))
    window: float = 3.0
    every: float | None = None
    auto_k: float | None = 1.0
    smooth: bool = True
    scale: tuple[float, float] | None = None
    #: Epoch times given directly (None: from ``every``).
    at: FloatArray | None = None


@dataclass(frozen=True)
class EpochResult:
    """One epoch: its contracted box, the box of its own search, an estimate, its status."""

    t: float
    lo: tuple[float, ...] | None
    hi: tuple[float, ...] | None
    estimate: tuple[float, ...] | None
    status: str
    own: EpochBox

    @property
    def area(self) -> float | None:
        if self.lo is None or self.hi is None:
            return None
        return float(np.prod(np.subtract(self.hi, self.lo)))

    def contains(self, point: Sequence[float] | FloatArray) -> bool:
        if self.lo is None or self.hi is None:
            return False
        p = np.asarray(point, dtype=np.float64)
        return bool(np.all((np.asarray(self.lo) <= p) & (p <= np.asarray(self.hi))))


@dataclass(frozen=True)
class LocateResult:
    """Every epoch's result, the assumptions they rest on and the CPU time."""

    epochs: list[EpochResult]
    assumptions: dict[str, Any]
    timing: dict[str, float]
    sweeps: int


def locate(
    times: FloatArray,
    beacon_ids: Sequence[str],
    ranges: FloatArray,
    anchors: Mapping[str, Anchor],
    motion: MotionBound,
    options: LocateOptions | None = None,
    *,
    known: Mapping[float, EpochBox] | None = None,
    on_search: Callable[[EpochBox], None] | None = None,
) -> LocateResult:
    """Locate the robot at every epoch of the ranges ``(times, beacon_ids, ranges)``.

    ``known``: own search results by epoch time, used instead of searching
    (those a resumed run read back); ``on_search`` is called with each
    epoch's own result as soon as it is searched (``sosbox locate`` streams
    it), in time order.
    """
    opts = options or LocateOptions()
    started = time.process_time()
    at = (
        opts.at
        if opts.at is not None
        else epoch_times(np.asarray(times, dtype=np.float64), opts.every)
    )
    epochs = epochs_of(times, beacon_ids, ranges, anchors, motion, opts.window, at, opts.scale)
    own = _own_boxes(epochs, opts, known or {}, on_search)
    searched = time.process_time() - started
    dim = len(next(iter(anchors.values())).centre)
    lo = np.array([b.lo if b.lo is not None else (np.nan,) * dim for b in own], dtype=np.float64)
    hi = np.array([b.hi if b.hi is not None else (np.nan,) * dim for b in own], dtype=np.float64)
    contradicted = np.zeros(len(own), dtype=bool)
    sweeps = 0
    if opts.smooth and len(own) > 1:
        lo, hi, contradicted, sweeps = contract_tube(at, lo, hi, motion)
    results = [
        _result(epoch, box, lo[k], hi[k], bool(contradicted[k]), opts.model)
        for k, (epoch, box) in enumerate(zip(epochs, own, strict=True))
    ]
    results = _interpolated_estimates(results)
    if isinstance(motion, OdometryBound) and len(results) > 1:
        data = anchored_ranges(times, beacon_ids, ranges, anchors, opts.scale)
        results = _smoothed(results, data, motion, opts.model.error_bound)
    total = time.process_time() - started
    assumptions = {
        "error_bound": opts.model.error_bound,
        "scale_interval": None if opts.scale is None else list(opts.scale),
        "motion": motion.describe(),
        "window": opts.window,
        "outliers": {"auto": opts.auto_k}
        if opts.auto_k is not None
        else opts.settings.outlier_fraction,
    }
    n = max(len(own), 1)
    timing = {"search": searched, "total": total, "per_epoch": total / n}
    return LocateResult(results, assumptions, timing, sweeps)


def _smoothed(
    results: list[EpochResult],
    data: tuple[FloatArray, list[str], FloatArray, FloatArray, FloatArray],
    motion: OdometryBound,
    error_bound: float,
) -> list[EpochResult]:
    """The estimates replaced by the smoothed path (:func:`smooth_path`), each inside its box."""
    t_range, _, r, centres, slack = data
    at = np.array([e.t for e in results])
    dim = centres.shape[1]
    lo = np.array([e.lo if e.lo is not None else (-np.inf,) * dim for e in results], dtype=float)
    hi = np.array([e.hi if e.hi is not None else (np.inf,) * dim for e in results], dtype=float)
    start = np.array(
        [e.estimate if e.estimate is not None else (0.0,) * dim for e in results], dtype=float
    )
    nearest = np.clip(np.searchsorted(at, t_range), 1, at.size - 1)
    nearest = np.where(
        np.abs(at[nearest - 1] - t_range) <= np.abs(at[nearest] - t_range), nearest - 1, nearest
    )
    offset = np.array(
        [
            motion.radius(float(at[k]), np.array([tj]))[0]
            for k, tj in zip(nearest, t_range, strict=True)
        ]
    )
    usable = np.isfinite(offset)
    sigma = error_bound / 2 + slack + offset
    travelled = motion.odometry.travelled_between(at[:-1], at[1:])
    steps = travelled * _chord_factor(motion.odometry, at)
    step_sigma = (motion.per_metre * travelled + motion.floor) / 2
    if not np.all(np.isfinite(steps)):
        return results
    path = smooth_path(
        start,
        lo,
        hi,
        (r[usable], centres[usable], nearest[usable].astype(np.int64), sigma[usable]),
        steps,
        step_sigma,
    )
    return [
        EpochResult(e.t, e.lo, e.hi, tuple(float(v) for v in x), e.status, e.own)
        if e.lo is not None
        else e
        for e, x in zip(results, path, strict=True)
    ]


def _chord_factor(odometry: Any, at: FloatArray) -> FloatArray:
    """Chord over arc between consecutive epochs: ``sin(a / 2) / (a / 2)``, ``a`` the heading
    change the odometry saw between them (a constant turn rate); 1 without headings.

    Only the estimate uses it: a path of length ``L`` turning by ``a`` ends about
    ``L sin(a/2) / (a/2)`` from its start, so epochs far apart on a curve are not pulled
    a whole ``L`` apart.  The boxes never use a heading.
    """
    turns = getattr(odometry, "heading_change", None)
    if turns is None:
        return np.ones(at.size - 1)
    heading = np.concatenate([[0.0], np.cumsum(np.asarray(turns, dtype=np.float64)[1:])])
    change = np.abs(np.diff(np.interp(at, odometry.t, heading)))
    half = np.maximum(change / 2, 1e-12)
    return np.asarray(np.where(change > 1e-9, np.sin(half) / half, 1.0), dtype=np.float64)


def _interpolated_estimates(results: list[EpochResult]) -> list[EpochResult]:
    """The estimate of an epoch whose box came from its neighbours only: the estimates of the
    epochs with ranges, interpolated linearly in time, clipped into its box."""
    fitted = [r for r in results if r.own.lo is not None and r.estimate is not None]
    if not fitted:
        return results
    t = np.array([r.t for r in fitted])
    points = np.array([r.estimate for r in fitted], dtype=np.float64)
    out = []
    for r in results:
        if r.own.lo is None and r.lo is not None and r.hi is not None:
            guess = np.array([np.interp(r.t, t, points[:, a]) for a in range(points.shape[1])])
            point = tuple(float(v) for v in np.clip(guess, r.lo, r.hi))
            r = EpochResult(r.t, r.lo, r.hi, point, r.status, r.own)
        out.append(r)
    return out


def _result(
    epoch: Epoch,
    box: EpochBox,
    lo: FloatArray,
    hi: FloatArray,
    contradicted: bool,
    model: BoundedError,
) -> EpochResult:
    if np.isnan(lo).any():
        return EpochResult(epoch.t, None, None, None, box.status, box)
    clo, chi = tuple(float(v) for v in lo), tuple(float(v) for v in hi)
    if box.lo is None:  # a box from the neighbours only: its centre
        centre = tuple(float(v) for v in (np.asarray(lo) + np.asarray(hi)) / 2)
        # An epoch whose own search proved its assumptions fail stays "empty".
        status = "empty" if box.status == "empty" else "from_neighbours"
        return EpochResult(epoch.t, clo, chi, centre, status, box)
    point = estimate_in_box(epoch, model, np.asarray(clo), np.asarray(chi), box.witness)
    status = "contradicted" if contradicted else box.status
    return EpochResult(epoch.t, clo, chi, point, status, box)


def _own_boxes(
    epochs: Sequence[Epoch],
    opts: LocateOptions,
    known: Mapping[float, EpochBox],
    on_search: Callable[[EpochBox], None] | None,
) -> list[EpochBox]:
    """Each epoch's own search result: ``known[t]`` if given, else searched (and reported)."""
    out = []
    for e in epochs:
        box = known.get(e.t)
        if box is None:
            box = search_epoch(e, opts.model, opts.settings, opts.auto_k)
            if on_search is not None:
                on_search(box)
        out.append(box)
    return out
