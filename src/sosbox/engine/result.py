"""What a search returns: a paving of surviving leaves, its clusters and counts."""

from __future__ import annotations

import json
import operator
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import Box, FloatArray, box_sizes, points_in_boxes
from sosbox.core.recentre import shift_outward
from sosbox.engine.leaves import LEAF_KINDS, LeafKind, LeafSet, corner_order
from sosbox.engine.ranking import Cluster, cluster_labels, cluster_tol, rank_clusters

__all__ = [
    "LEAF_KINDS",
    "STOP_REASONS",
    "Cluster",
    "LeafKind",
    "ProjectedResult",
    "SearchResult",
    "SearchStats",
    "StopReason",
    "merged_backend_info",
    "merged_explored",
]


class StopReason(StrEnum):
    """Why a search ended (:attr:`SearchResult.stop_reason`).

    ``str``-valued, so a member equals, hashes and serialises as its value
    (``"exhausted"``, ...): the JSON is the same as with plain strings.
    """

    EXHAUSTED = "exhausted"
    """The frontier ran out: every surviving box is a settled or dead-end leaf."""
    MAX_BOXES = "max_boxes"
    """The ``max_boxes`` guard fired."""
    TIME_BUDGET = "time_budget"
    """The ``time_budget`` guard fired."""


#: The values of :class:`StopReason`.
STOP_REASONS: tuple[str, ...] = tuple(reason.value for reason in StopReason)


@dataclass
class SearchStats:
    """Work counters of one search.

    ``tests`` counts (box, measurement) pairs examined; ``inherited`` pairs settled by a
    parent's certificate or inside proof without a test; ``decided_by_samples``
    constraint tests settled by a sign change at the box's corners and centre;
    ``solves`` positivity problems sent to the backend (with the fused separable test,
    closed forms evaluated: one per pair and constraint, and no sample test);
    ``proven_inside`` inequality constraints proven to hold on a whole box;
    ``certificates`` verified certificates (each prunes a pair);
    ``certificates_rejected`` proposed certificates that failed verification;
    ``undecided`` failed solves plus rejected certificates; ``tightened`` min-size
    leaves split again to shrink a small cluster's hull; ``solver_errors`` solves that
    raised inside the backend (counted among ``undecided``).
    """

    boxes_evaluated: int = 0
    levels: int = 0
    tests: int = 0
    decided_by_samples: int = 0
    inherited: int = 0
    proven_inside: int = 0
    solves: int = 0
    certificates: int = 0
    certificates_rejected: int = 0
    undecided: int = 0
    solver_errors: int = 0
    fallback_splits: int = 0
    tightened: int = 0


@dataclass
class SearchResult:
    """Outcome of :func:`~sosbox.engine.search.branch_and_prune`.

    Every point at which at most ``outliers_tolerated`` measurements are
    violated lies in the union of the leaves (given sound certificates); with
    noisy data the leaves are the smallest boxes consistent with that many.
    ``backend_info`` is what the backend reported of its run: ``chosen``, the
    backend that decided (e.g. ``"separable"``, ``"batched+clarabel"``), and
    its own counts (``fallback_decided``, ``fallback_failed``, ...).

    ``leaf_kinds`` holds :class:`~sosbox.engine.leaves.LeafKind` values
    (int8); :data:`LEAF_KINDS` names them (``"resolved"``, ``"dead_end"``,
    ``"unfinished"``) as in :meth:`to_dict`.
    """

    family: str
    initial_box: Box
    n_measurements: int
    outliers_tolerated: int
    leaves_lo: FloatArray
    leaves_hi: FloatArray
    leaf_outliers: NDArray[np.int64]
    leaf_kinds: NDArray[np.int8]
    clusters: list[Cluster]
    stop_reason: str
    stats: SearchStats
    settings: dict[str, Any]
    elapsed: float
    explored: list[tuple[FloatArray, FloatArray]] = field(default_factory=list)
    backend_info: dict[str, Any] = field(default_factory=dict)

    @property
    def best(self) -> Cluster | None:
        """The best cluster (None if the paving is empty).

        Clusters that reached ``min_size`` come first, then those whose
        smallest leaf is smallest; within one resolution, fewest certified
        outliers, then most support (leaves), then smallest hull.
        """
        return self.clusters[0] if self.clusters else None

    @property
    def n_leaves(self) -> int:
        """Number of leaves in the paving."""
        return int(self.leaves_lo.shape[0])

    @property
    def complete(self) -> bool:
        """True when the search ran to the end (no guard stopped it)."""
        return self.stop_reason == StopReason.EXHAUSTED

    def contains(self, point: Any, tol: float = 0.0) -> bool:
        """Whether some leaf contains ``point`` (enlarged by ``tol``)."""
        return bool(np.any(points_in_boxes(point, self.leaves_lo, self.leaves_hi, tol)))

    def to_dict(self, include_leaves: bool = True) -> dict[str, Any]:
        """JSON-ready form (leaves optional, they can be many)."""
        best = self.best
        out: dict[str, Any] = {
            "family": self.family,
            "initial_box": {"lo": list(self.initial_box.lo), "hi": list(self.initial_box.hi)},
            "n_measurements": self.n_measurements,
            "outliers_tolerated": self.outliers_tolerated,
            "stop_reason": self.stop_reason,
            "best": self._cluster_dict(best) if best else None,
            "clusters": [self._cluster_dict(c) for c in self.clusters],
            "n_leaves": self.n_leaves,
            "stats": asdict(self.stats),
            "backend": dict(self.backend_info),
            "settings": self.settings,
            "elapsed": self.elapsed,
        }
        if include_leaves:
            out["leaves"] = [
                {
                    "lo": lo.tolist(),
                    "hi": hi.tolist(),
                    "outliers": int(k),
                    "kind": LEAF_KINDS[int(kind)],
                }
                for lo, hi, k, kind in zip(
                    self.leaves_lo, self.leaves_hi, self.leaf_outliers, self.leaf_kinds, strict=True
                )
            ]
        return out

    @classmethod
    def merge(cls, parts: Sequence[SearchResult], clusters: bool = True) -> SearchResult:
        """One result from the results of disjoint parts of one search (its subtrees).

        The parts (at least one) must share family, initial box, number of
        measurements, tolerated outliers and settings (``ValueError``
        otherwise); :mod:`~sosbox.engine.subtree` makes such parts.

        * Leaves: every part's, in the canonical order
          (:func:`~sosbox.engine.leaves.corner_order`) that the serial search
          uses too; clusters are computed over all of them and ranked (the
          parts' own are not used; ``clusters=False`` leaves them empty, for
          a caller that changes the leaves next).
        * ``stats``: sums, except ``levels``, the deepest part's (parts count
          levels from the root, so levels are a depth, not work).
        * ``explored``: level by level, the boxes of every part, canonically
          ordered.
        * ``stop_reason``: ``"time_budget"`` if a part stopped on it, else
          ``"max_boxes"`` if one did, else ``"exhausted"``.
        * ``elapsed``: the sum over the parts, the time spent searching (not
          the wall time when parts ran in parallel).
        * ``backend_info``: numeric counts summed; other entries (``chosen``)
          from the first part that has them.

        Global passes over the whole paving (tightening small loose
        clusters) are not done here: the merged result equals the serial one
        exactly when the serial search tightened nothing
        (``stats.tightened == 0``); :func:`~sosbox.engine.subtree.finish`
        merges and then tightens, which gives the serial result in general.
        """
        if not parts:
            raise ValueError("merge needs at least one part")
        first = parts[0]
        for part in parts[1:]:
            for name in ("family", "initial_box", "n_measurements", "outliers_tolerated"):
                if getattr(part, name) != getattr(first, name):
                    raise ValueError(f"parts of different searches: their {name} differ")
            if part.settings != first.settings:
                raise ValueError("parts of different searches: their settings differ")
        leaves = LeafSet.concatenate(
            [LeafSet(p.leaves_lo, p.leaves_hi, p.leaf_outliers, p.leaf_kinds) for p in parts],
            first.dim,
        ).sorted_by_corner()
        ranked: list[Cluster] = []
        if clusters and len(leaves):
            ranked = rank_clusters(leaves, cluster_labels(leaves, cluster_tol(first.initial_box)))
        reasons = {p.stop_reason for p in parts}
        guards = (StopReason.TIME_BUDGET, StopReason.MAX_BOXES)
        stop = next((r for r in guards if r in reasons), StopReason.EXHAUSTED)
        return replace(
            first,
            leaves_lo=leaves.lo,
            leaves_hi=leaves.hi,
            leaf_outliers=leaves.outliers,
            leaf_kinds=leaves.kind,
            clusters=ranked,
            stop_reason=stop,
            stats=_merged_stats([p.stats for p in parts]),
            elapsed=float(sum(p.elapsed for p in parts)),
            explored=merged_explored([p.explored for p in parts]),
            backend_info=merged_backend_info([p.backend_info for p in parts]),
        )

    def cluster_kind(self, cluster: Cluster) -> str:
        """``"resolved"`` if a leaf of ``cluster`` reached the resolution or was proven
        inside, else ``"unfinished"`` if a guard left one on the frontier, else ``"dead_end"``.
        """
        kinds = self.leaf_kinds[list(cluster.leaves)]
        if np.any((kinds == LeafKind.RESOLVED) | (kinds == LeafKind.INSIDE)):
            return LeafKind.RESOLVED.label
        if np.any(kinds == LeafKind.UNFINISHED):
            return LeafKind.UNFINISHED.label
        return LeafKind.DEAD_END.label

    def _cluster_dict(self, cluster: Cluster) -> dict[str, Any]:
        return {**cluster.to_dict(), "kind": self.cluster_kind(cluster)}

    def to_json(self, include_leaves: bool = True) -> str:
        """Serialise :meth:`to_dict` as JSON."""
        return json.dumps(self.to_dict(include_leaves), indent=2)

    def translated(self, offset: Any) -> SearchResult:
        """The same result with every box moved by ``offset``.

        Corners are rounded outward (one ulp; a zero offset changes nothing),
        so a moved box never loses a point of the exact translate: a search
        run in local coordinates
        (``x - offset``, better conditioned far from the origin) can be
        reported in the original ones without losing its guarantee.
        """

        def moved(lo: Any, hi: Any) -> tuple[FloatArray, FloatArray]:
            return shift_outward(lo, hi, offset)

        clusters = []
        for c in self.clusters:
            lo, hi = moved(c.lo, c.hi)
            clusters.append(replace(c, lo=tuple(map(float, lo)), hi=tuple(map(float, hi))))
        box_lo, box_hi = moved(self.initial_box.lo, self.initial_box.hi)
        leaves_lo, leaves_hi = moved(self.leaves_lo, self.leaves_hi)
        return replace(
            self,
            initial_box=Box.from_bounds(box_lo.tolist(), box_hi.tolist()),
            leaves_lo=leaves_lo,
            leaves_hi=leaves_hi,
            clusters=clusters,
            explored=[moved(lo, hi) for lo, hi in self.explored],
        )

    @property
    def leaf_sizes(self) -> FloatArray:
        """Sizes of the leaves."""
        return box_sizes(self.leaves_lo, self.leaves_hi)

    @property
    def dim(self) -> int:
        """Number of axes of the boxes."""
        return self.initial_box.dim

    def surviving_interval(self, axis: int) -> tuple[float, float] | None:
        """``[min lo_k, max hi_k]`` over the resolved and unfinished leaves, ``k = axis``.

        Dead ends hold no point with at most ``outliers_tolerated`` violated
        measurements, so every such point has its coordinate ``k`` in this
        interval (None: no such leaf, hence no such point in a complete search).
        """
        k = _axis_index(axis, self.dim)
        alive = self.leaf_kinds != LeafKind.DEAD_END
        if not alive.any():
            return None
        return float(self.leaves_lo[alive, k].min()), float(self.leaves_hi[alive, k].max())

    def project(self, axes: Sequence[int], gap: float | None = None) -> ProjectedResult:
        """The result on the axes ``axes`` (in that order): every box restricted to them.

        Leaves, the initial box and the explored boxes keep their coordinates
        on ``axes``.  A point lies in a projected leaf iff some point of the
        leaf projects onto it, so :meth:`contains` on the projection holds
        every projected point with at most ``outliers_tolerated`` violated
        measurements.  Projected leaves may overlap.

        The clusters are those of the projection: projected leaves within
        ``gap`` of each other on every axis are connected (default: the
        search's own tolerance, ``1e-9`` of the projected initial box's
        largest width), dead ends apart, ranked as in the search.  Leaves
        apart in the full space (at two values of an unprojected unknown) may
        so join one cluster.

        Raises
        ------
        ValueError
            ``axes`` not distinct indices of this result's axes, or ``gap``
            negative or not finite.
        """
        picked = _axes(axes, self.dim)
        cols = list(picked)
        if gap is not None and not (np.isfinite(gap) and gap >= 0):
            raise ValueError(f"gap must be a finite number >= 0, got {gap!r}")

        def cut(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
            return lo[..., cols], hi[..., cols]

        initial = Box(
            tuple(self.initial_box.lo[k] for k in cols),
            tuple(self.initial_box.hi[k] for k in cols),
        )
        leaves = LeafSet(
            self.leaves_lo[:, cols], self.leaves_hi[:, cols], self.leaf_outliers, self.leaf_kinds
        )
        tol = cluster_tol(initial) if gap is None else float(gap)
        values = {f.name: getattr(self, f.name) for f in fields(SearchResult)}
        values.update(
            initial_box=initial,
            leaves_lo=leaves.lo,
            leaves_hi=leaves.hi,
            clusters=rank_clusters(leaves, cluster_labels(leaves, tol)) if len(leaves) else [],
            explored=[cut(lo, hi) for lo, hi in self.explored],
        )
        return ProjectedResult(**values, axes=tuple(self._source_axes()[k] for k in cols))

    def _source_axes(self) -> tuple[int, ...]:
        """The axes of the searched family that this result's axes are."""
        return tuple(range(self.dim))


@dataclass
class ProjectedResult(SearchResult):
    """A :class:`SearchResult` restricted to some axes (:meth:`SearchResult.project`).

    ``axes`` are the searched family's axes kept, in order (axis ``j`` of the
    projection is axis ``axes[j]`` of the search).  :meth:`to_dict` records them.
    """

    axes: tuple[int, ...] = ()

    def to_dict(self, include_leaves: bool = True) -> dict[str, Any]:
        """JSON-ready form: :meth:`SearchResult.to_dict` with ``axes`` after ``family``."""
        out = super().to_dict(include_leaves)
        return {"family": out.pop("family"), "axes": list(self.axes), **out}

    def _source_axes(self) -> tuple[int, ...]:
        return self.axes


def merged_explored(
    parts: Sequence[Sequence[tuple[FloatArray, FloatArray]]],
) -> list[tuple[FloatArray, FloatArray]]:
    """Per level, the explored boxes of all ``parts`` (lists by level), in canonical order."""
    merged = []
    for level in range(max((len(p) for p in parts), default=0)):
        boxes = [p[level] for p in parts if level < len(p)]
        lo = np.concatenate([b[0] for b in boxes])
        hi = np.concatenate([b[1] for b in boxes])
        order = corner_order(lo, hi)
        merged.append((lo[order], hi[order]))
    return merged


def _merged_stats(parts: Sequence[SearchStats]) -> SearchStats:
    """Counters summed, ``levels`` (a depth) the largest."""
    values = {f.name: sum(getattr(p, f.name) for p in parts) for f in fields(SearchStats)}
    values["levels"] = max(p.levels for p in parts)
    return SearchStats(**values)


def merged_backend_info(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Numbers summed over the parts; any other entry from the first part that has it."""
    merged: dict[str, Any] = {}
    for info in parts:
        for key, value in info.items():
            if key not in merged:
                merged[key] = value
            elif _is_count(value) and _is_count(merged[key]):
                merged[key] += value
    return merged


def _is_count(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _axis_index(axis: object, dim: int) -> int:
    """``axis`` as an index in ``range(dim)`` (``ValueError`` otherwise)."""
    try:
        k = operator.index(axis)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"an axis must be an integer, got {axis!r}") from None
    if not 0 <= k < dim:
        raise ValueError(f"axis {k} is out of range for {dim} axes")
    return k


def _axes(axes: Sequence[int], dim: int) -> tuple[int, ...]:
    """``axes`` as distinct indices in ``range(dim)``, at least one (``ValueError`` otherwise)."""
    if isinstance(axes, str | bytes):
        raise ValueError(f"axes must be a sequence of integers, got {axes!r}")
    picked = tuple(_axis_index(a, dim) for a in axes)
    if not picked or len(set(picked)) != len(picked):
        raise ValueError(f"axes must be distinct and at least one, got {list(picked)}")
    return picked
