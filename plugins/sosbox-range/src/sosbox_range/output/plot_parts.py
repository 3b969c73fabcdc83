"""The pieces of the map figure: what each panel draws, from one beacon's result.

:mod:`sosbox_range.output.plot` lays the panels out; this module draws into a given
matplotlib ``Axes``: the overview (path, box outlines, estimates, truths and a
tag per beacon placed clear of the ticks and of the other tags), the zoom of one
beacon (its box, the leaves of its best cluster, the other clusters, the truth)
and a scale bar.  matplotlib itself is imported by the caller (lazily).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox_range.estimators.registry import EstimateResult
from sosbox_range.mapping.results import BeaconOutcome, BeaconResult

__all__ = [
    "COLOURS",
    "best_leaves",
    "box_quads",
    "colour",
    "draw_overview",
    "draw_zoom",
    "explored_boxes",
    "limits",
    "nice_length",
    "place_tags",
    "scale_bar",
    "zoom_title",
    "zoom_window",
]

COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")

Axes2 = tuple[int, int]


def colour(k: int) -> str:
    """The colour of the ``k``-th beacon."""
    return COLOURS[k % len(COLOURS)]


def box_quads(lo: NDArray[np.float64], hi: NDArray[np.float64], axes: Axes2) -> Any:
    """The corners of boxes ``lo``/``hi`` (n x d) projected on ``axes``, as n x 4 x 2."""
    i, j = axes
    return np.stack(
        [
            np.column_stack([lo[:, i], lo[:, j]]),
            np.column_stack([hi[:, i], lo[:, j]]),
            np.column_stack([hi[:, i], hi[:, j]]),
            np.column_stack([lo[:, i], hi[:, j]]),
        ],
        axis=1,
    )


def _rectangle(lo: Sequence[float], hi: Sequence[float], axes: Axes2, **style: Any) -> Any:
    from matplotlib.patches import Rectangle

    i, j = axes
    return Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], **style)


def explored_boxes(b: BeaconOutcome) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Every box the search of ``b`` evaluated (none unless it recorded them)."""
    search = b.search if isinstance(b, BeaconResult) else None
    levels = search.explored if search is not None else []
    if not levels:
        return np.zeros((0, b.dim)), np.zeros((0, b.dim))
    return (
        np.concatenate([level[0] for level in levels]),
        np.concatenate([level[1] for level in levels]),
    )


def best_leaves(b: BeaconOutcome) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The leaves of ``b``'s best cluster (none without the search or a cluster)."""
    if not isinstance(b, BeaconResult) or b.search is None or not b.clusters:
        return np.zeros((0, b.dim)), np.zeros((0, b.dim))
    idx = list(b.clusters[0].leaves)
    return b.search.leaves_lo[idx], b.search.leaves_hi[idx]


def _add_boxes(
    ax: Any, lo: NDArray[np.float64], hi: NDArray[np.float64], axes: Axes2, **style: Any
) -> None:
    from matplotlib.collections import PolyCollection

    if lo.shape[0]:
        ax.add_collection(PolyCollection(box_quads(lo, hi, axes), **style), autolim=False)


def _add_explored(
    ax: Any, b: BeaconOutcome, axes: Axes2, c: str, min_width: float, filled: bool
) -> None:
    """Explored boxes at least ``min_width`` wide (smaller ones are sub-pixel).

    Faintly filled on the overview; outlined only in a zoom, where they nest
    many deep and fills would add up to a solid colour.
    """
    lo, hi = explored_boxes(b)
    i, j = axes
    wide = np.maximum(hi[:, i] - lo[:, i], hi[:, j] - lo[:, j]) >= min_width
    style = {"fc": c, "alpha": 0.06} if filled else {"fc": "none", "alpha": 0.3}
    _add_boxes(ax, lo[wide], hi[wide], axes, ec=c, lw=0.3, zorder=1, **style)


def _draw_path(ax: Any, path: NDArray[np.float64], axes: Axes2, as_line: bool) -> None:
    """The robot trajectory (a line) or its positions at the ranges (dots)."""
    i, j = axes
    if path.shape[1] <= max(axes):
        return
    if as_line:
        ax.plot(path[:, i], path[:, j], color="0.45", lw=0.6, zorder=2)
    else:
        ax.plot(path[:, i], path[:, j], ".", color="0.45", ms=1.2, zorder=2)


def _draw_truth(ax: Any, b: BeaconOutcome, axes: Axes2, ms: float) -> None:
    if b.truth is not None:
        i, j = axes
        ax.plot(b.truth[i], b.truth[j], "o", color="red", mec="darkred", ms=ms, zorder=7)


def draw_overview(
    ax: Any,
    beacons: Sequence[BeaconOutcome],
    axes: Axes2,
    path: NDArray[np.float64],
    as_line: bool,
    show_explored: bool,
) -> None:
    """The whole map on ``axes``: path, (explored boxes,) box outlines, estimates, truths."""
    i, j = axes
    _draw_path(ax, path, axes, as_line)
    x0, x1, y0, y1 = limits(beacons, axes, path)
    for k, b in enumerate(beacons):
        c = colour(k)
        if show_explored:
            _add_explored(ax, b, axes, c, 3e-3 * max(x1 - x0, y1 - y0), True)
        if b.box is not None:
            lo, hi = b.box
            ax.add_patch(_rectangle(lo, hi, axes, fc=c, alpha=0.3, ec="none", zorder=3))
            ax.add_patch(_rectangle(lo, hi, axes, fill=False, ec=c, lw=1.4, zorder=4))
        centre = b.estimate
        if centre is not None:
            # a marker of fixed size, so that a box of 1 m² on a 90 m map is still seen
            style = (
                {"marker": "x", "mec": c, "mew": 2.0, "ms": 8}
                if isinstance(b, EstimateResult)
                else {"marker": "s", "mec": "white", "mew": 0.6, "ms": 6}
            )
            ax.plot(centre[i], centre[j], ls="", color=c, zorder=6, **style)
        _draw_truth(ax, b, axes, 4.0)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.grid(True, lw=0.3, alpha=0.5)


def limits(
    beacons: Sequence[BeaconOutcome], axes: Axes2, path: NDArray[np.float64]
) -> tuple[float, float, float, float]:
    """Overview limits: the path, the truths, the boxes and estimates, with a 6 % margin."""
    cols = list(axes)
    pts = [path[:, cols]] if path.shape[1] > max(axes) else []
    for b in beacons:
        for p in (b.truth, b.estimate):
            if p is not None:
                pts.append(np.asarray([p])[:, cols])
        if b.box is not None:
            pts.append(np.asarray(b.box)[:, cols])
    if not pts:
        return -1.0, 1.0, -1.0, 1.0
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.06 * max(float(np.max(hi - lo)), 1e-6)
    return lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad


def zoom_window(b: BeaconOutcome, axes: Axes2) -> tuple[float, float, float, float] | None:
    """A square window around ``b``'s box, truth and estimate (None if it has none).

    Its side is 1.6 times the largest extent of what it shows (at least 2 cm),
    so the box fills most of the zoom whatever its size.
    """
    cols = list(axes)
    pts = [np.asarray([p])[:, cols] for p in (b.truth, b.estimate) if p is not None]
    if b.box is not None:
        pts.append(np.asarray(b.box)[:, cols])
    if not pts:
        return None
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    mid, half = (lo + hi) / 2, max(0.8 * float(np.max(hi - lo)), 0.01)
    return mid[0] - half, mid[0] + half, mid[1] - half, mid[1] + half


def draw_zoom(ax: Any, b: BeaconOutcome, k: int, axes: Axes2, show_explored: bool) -> None:
    """One beacon at a readable scale: leaves of the best cluster, box, clusters, truth."""
    c = colour(k)
    window = zoom_window(b, axes)
    ax.set_xticks([])
    ax.set_yticks([])
    for side in ax.spines.values():
        side.set(ec=c, lw=1.2)
    if window is None:
        ax.text(0.5, 0.5, "no box", ha="center", va="center", transform=ax.transAxes)
        return
    x0, x1, y0, y1 = window
    if show_explored:
        _add_explored(ax, b, axes, c, 3e-3 * (x1 - x0), False)
    lo, hi = best_leaves(b)
    _add_boxes(ax, lo, hi, axes, fc=c, ec="none", alpha=0.35, zorder=3)
    for cl in b.clusters[1:] if isinstance(b, BeaconResult) else ():
        ax.add_patch(_rectangle(cl.lo, cl.hi, axes, fill=False, ec=c, lw=0.9, ls="--", zorder=4))
    if b.box is not None:
        ax.add_patch(_rectangle(*b.box, axes, fill=False, ec=c, lw=1.6, zorder=5))
    i, j = axes
    if b.estimate is not None:
        marker = "x" if isinstance(b, EstimateResult) else "+"
        ax.plot(b.estimate[i], b.estimate[j], marker, color="black", ms=7, mew=1.2, zorder=6)
    _draw_truth(ax, b, axes, 5.0)
    if b.box is None and b.estimate is None:
        ax.text(0.5, 0.3, "no box", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    scale_bar(ax, x1 - x0)


def nice_length(span: float) -> float:
    """The largest 1, 2 or 5 times a power of ten not above a quarter of ``span``."""
    target = span / 4
    k = math.floor(math.log10(target))
    return next(m * 10.0**k for m in (5, 2, 1) if m * 10.0**k <= target * (1 + 1e-9))


def scale_bar(ax: Any, span: float, loc: str = "lower right") -> Any:
    """A scale bar of :func:`nice_length` metres in data units of ``ax`` (x axis)."""
    from matplotlib.font_manager import FontProperties
    from mpl_toolkits.axes_grid1.anchored_artists import (  # type: ignore[import-untyped]
        AnchoredSizeBar,
    )

    length = nice_length(span)
    bar = AnchoredSizeBar(
        ax.transData,
        length,
        f"{length:g} m",
        loc,
        pad=0.3,
        sep=2,
        borderpad=0.4,
        frameon=True,
        size_vertical=0,
        fontproperties=FontProperties(size=7),
    )
    bar.patch.set(fc="white", ec="none", alpha=0.8)
    ax.add_artist(bar)
    return bar


def _count(n: int, word: str) -> str:
    return f"{n} {word}{'s' * (n != 1)}"


def zoom_title(b: BeaconOutcome) -> str:
    """Two lines: the beacon's id and its size (and error), then its outlier counts.

    ``c`` certified outliers is the fewest ranges certified inconsistent over
    the leaves of the best cluster: wherever the beacon is in those leaves, at
    least ``c`` of its ``n`` ranges are wrong; ``t`` is the tolerated budget.
    """
    unit = "m²" if b.dim == 2 else "m³"
    err = "" if b.error is None else f", error {b.error:.2g} m"
    if isinstance(b, EstimateResult):
        if b.point is None:
            return f"beacon {b.id}\n{b.method}: no estimate"
        return f"beacon {b.id}{err}\n{b.method}, {_count(b.n_measurements, 'range')}"
    if b.box is None:
        return f"beacon {b.id}: {b.status}\n{_count(b.n_measurements, 'range')}"
    size = b.size or 0.0
    head = f"beacon {b.id}: {size:.3g} {unit}{err}"
    certified = f"{b.outliers} certified" if b.outliers else "none certified"
    return f"{head}\noutliers: {certified}, {b.outliers_tolerated} tolerated of {b.n_measurements}"


def _extent(tag: Any, renderer: Any) -> Any:
    """The display box of a tag's text and its frame (the arrow left out)."""
    from matplotlib.text import Text

    return Text.get_window_extent(tag, renderer).padded(3)


#: Offsets (points) tried in turn for a tag, from its beacon's marker.
_OFFSETS = tuple(
    (s * dx, s * dy)
    for s in (1.0, 2.2, 3.6)
    for dx, dy in ((8, 8), (-8, 8), (8, -8), (-8, -8), (0, 11), (0, -11), (11, 0), (-11, 0))
)


def place_tags(ax: Any, beacons: Sequence[BeaconOutcome], axes: Axes2, renderer: Any) -> list[Any]:
    """Tag each beacon on ``ax`` with its id, inside the axes and clear of the other tags.

    Each tag tries the offsets of :data:`_OFFSETS` from its beacon (truth, else
    estimate) and keeps the first whose text box lies inside the axes (so it
    covers no tick label) and overlaps no tag placed before and no beacon
    marker; if none does, the one with the fewest overlaps.  ``renderer`` must
    belong to the figure after its layout is done, as the boxes are measured.
    """
    i, j = axes
    frame = ax.get_window_extent(renderer).padded(-2)
    anchors = [b.truth if b.truth is not None else b.estimate for b in beacons]
    marks = [
        ax.transData.transform((p[i], p[j])) for p in anchors if p is not None
    ]  # display coordinates of the markers, each kept clear by 5 px
    taken: list[Any] = []
    tags: list[Any] = []
    for k, (b, p) in enumerate(zip(beacons, anchors, strict=True)):
        if p is None:
            continue
        best: tuple[int, Any] | None = None
        for dx, dy in _OFFSETS:
            tag = ax.annotate(
                b.id,
                (p[i], p[j]),
                xytext=(dx, dy),
                textcoords="offset points",
                ha="left" if dx > 0 else "right" if dx < 0 else "center",
                va="bottom" if dy > 0 else "top" if dy < 0 else "center",
                fontsize=9,
                color=colour(k),
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": colour(k), "lw": 0.8},
                arrowprops={"arrowstyle": "-", "color": colour(k), "lw": 0.6, "shrinkA": 0},
                annotation_clip=False,
                zorder=8,
                gid=f"tag-{b.id}",
            )
            tag.set_in_layout(False)
            box = _extent(tag, renderer)
            clashes = sum(box.overlaps(t) for t in taken) + sum(
                box.x0 - 5 < x < box.x1 + 5 and box.y0 - 5 < y < box.y1 + 5 for x, y in marks
            )
            inside = frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1)
            score = clashes + (0 if inside else 100)
            if best is None or score < best[0]:
                if best is not None:
                    best[1].remove()
                best = (score, tag)
            else:
                tag.remove()
            if score == 0:
                break
        if best is not None:
            taken.append(_extent(best[1], renderer))
            tags.append(best[1])
    return tags
