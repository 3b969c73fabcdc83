"""The results of a mapping: one beacon's (:class:`BeaconResult`) and the run's."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from sosbox.plugin_api import Cluster, SearchResult, points_in_boxes
from sosbox_range.estimators.registry import EstimateResult
from sosbox_range.mapping.options import MapOptions
from sosbox_range.models.range_models import Corners

if TYPE_CHECKING:
    from sosbox.plugin_api import LevelReport

__all__ = [
    "BeaconCallback",
    "BeaconOutcome",
    "BeaconResult",
    "LevelCallback",
    "MappingResult",
    "summary",
]


@dataclass(frozen=True)
class BeaconResult:
    """The sosbox search result of one beacon.

    ``box`` is the position hull of the best cluster of the paving (None when
    no box is consistent with all but ``outliers_tolerated`` measurements);
    ``centre`` is its centre and ``estimate`` the robust point fitted inside it
    (``point``: :meth:`~sosbox_range.mapping.point_estimate.PointEstimate.to_dict`;
    the centre when none was fitted); ``chosen`` the settings the beacon's
    data chose (:func:`~sosbox_range.mapping.choices.choose_for_beacon`; None:
    as given); ``extras`` the intervals of the model's extra
    unknowns over that cluster (``s`` for the scale model).  ``unknowns`` holds
    each extra unknown's certified interval: its projection over every
    surviving leaf (:meth:`~sosbox.engine.result.SearchResult.surviving_interval`),
    which holds every value consistent with all but ``outliers_tolerated``
    ranges.  ``budget`` records the data-tuned outlier budget
    (:func:`~sosbox_range.mapping.budget.tuned_budget`: the bracket ``c_lo``,
    ``c_hi``, ``K``, ``tolerated``, ``how``, ``first_pass``, ``witness``; None
    for a fixed fraction); ``tightening`` what the final tightening did
    (:func:`~sosbox_range.mapping.tighten.search_tightened`; None without one).
    ``cluster_kinds`` holds each cluster's kind (``resolved``, ``dead_end``,
    ``unfinished``: :meth:`~sosbox.engine.result.SearchResult.cluster_kind`).  With a truth
    position, ``contains_truth`` says whether the box contains it and
    ``error`` is ``|estimate - truth|`` in metres.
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
    extras: dict[str, tuple[float, float]] = field(default_factory=dict)
    unknowns: dict[str, tuple[float, float]] = field(default_factory=dict)
    budget: dict[str, Any] | None = None
    cluster_kinds: tuple[str, ...] = ()
    tightening: dict[str, Any] | None = None
    chosen: dict[str, Any] | None = None
    point: dict[str, Any] | None = None

    @property
    def scale(self) -> tuple[float, float] | None:
        """The certified interval of the scale ``s`` (None without a scale unknown)."""
        return self.unknowns.get("s")

    @property
    def method(self) -> str:
        """``sosbox``."""
        return "sosbox"

    @property
    def size(self) -> float | None:
        """Area (2D) or volume (3D) of ``box``."""
        return None if self.box is None else float(np.prod(np.subtract(self.box[1], self.box[0])))

    @property
    def centre(self) -> tuple[float, ...] | None:
        """The centre of ``box``."""
        if self.box is None:
            return None
        return tuple((a + b) / 2 for a, b in zip(*self.box, strict=True))

    @property
    def hull(self) -> Corners | None:
        """The position hull of every cluster (an ``ambiguous`` beacon's places together)."""
        if not self.clusters:
            return None
        lo = np.min([c.lo[: self.dim] for c in self.clusters], axis=0)
        hi = np.max([c.hi[: self.dim] for c in self.clusters], axis=0)
        return tuple(map(float, lo)), tuple(map(float, hi))

    @property
    def estimate(self) -> tuple[float, ...] | None:
        """The robust point estimate inside ``box`` (``point``) if fitted, else :attr:`centre`."""
        if self.point is not None and self.box is not None:
            return tuple(float(v) for v in self.point["point"])
        return self.centre

    @property
    def contains_truth(self) -> bool | None:
        """Whether ``box`` contains the truth (None without a truth position)."""
        if self.truth is None:
            return None
        return self.box is not None and _inside(self.truth, self.box)

    @property
    def truth_cluster(self) -> int | None:
        """Index of the first cluster whose hull contains the truth, if any."""
        if self.truth is not None:
            for k, c in enumerate(self.clusters):
                if _inside(self.truth, (c.lo[: self.dim], c.hi[: self.dim])):
                    return k
        return None

    @property
    def error(self) -> float | None:
        """Distance from ``estimate`` to the truth in metres."""
        est = self.estimate
        if self.truth is None or est is None:
            return None
        return float(np.linalg.norm(np.subtract(est, self.truth)))


#: The result of one beacon: a sosbox search or a baseline estimate.
BeaconOutcome = BeaconResult | EstimateResult


BeaconCallback = Callable[[BeaconOutcome], None]


#: ``on_level(beacon_id, report)``: a level of a beacon's search is done.
LevelCallback = Callable[[str, "LevelReport"], None]


def _inside(point: Sequence[float], corners: Corners) -> bool:
    return bool(points_in_boxes(point, corners[0], corners[1]))


@dataclass(frozen=True)
class MappingResult:
    """The results of all mapped beacons, with the options and timings.

    ``total`` is the search time summed over beacons; ``wall`` the elapsed
    wall-clock time of :func:`map_beacons` (smaller than ``total`` with jobs).
    The JSON form is :func:`sosbox_range.output.document.to_dict`.
    """

    source: str
    dim: int
    options: MapOptions
    beacons: tuple[BeaconOutcome, ...]
    total: float
    wall: float
    jobs: int = 1

    def beacon(self, beacon_id: str) -> BeaconOutcome:
        """The result of ``beacon_id``."""
        for b in self.beacons:
            if b.id == str(beacon_id):
                return b
        raise KeyError(beacon_id)


def summary(result: BeaconOutcome) -> BeaconOutcome:
    """``result`` without its search (leaves, explored boxes) and its clusters' leaf indices.

    What a worker sends back: everything the JSON, the table and the status
    need.  Estimates (no search) are returned as they are.
    """
    if not isinstance(result, BeaconResult) or result.search is None:
        return result
    clusters = tuple(replace(c, leaves=()) for c in result.clusters)
    return replace(result, search=None, clusters=clusters)
