"""Figures like the reference paper's: trajectory, true beacons, final and explored boxes.

2D results are drawn in one panel, 3D results in a top view (x, y) and a side
view (x, z).  Every final box is labelled ``B<id>: r = <outlier %>, a = <size>``
where r is the share of the beacon's ranges certified inconsistent with the
best box.  Rendering uses matplotlib's Agg backend (no display needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from sosbox_range.estimators import EstimateResult
from sosbox_range.mapping import BeaconOutcome, BeaconResult, MappingResult

__all__ = ["render", "save_figure"]

_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def _rects(lo: NDArray[np.float64], hi: NDArray[np.float64], axes: tuple[int, int]) -> Any:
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


def _point(b: BeaconOutcome) -> tuple[float, ...] | None:
    """A baseline's point estimate (drawn as a cross); None for a sosbox box."""
    return b.point if isinstance(b, EstimateResult) else None


def _label(b: BeaconOutcome) -> str:
    unit = "m²" if b.dim == 2 else "m³"
    if isinstance(b, EstimateResult):
        if b.point is None:
            return f"B{b.id}: {b.method}: no estimate"
        err = "" if b.error is None else f", error = {b.error:.2f} m"
        return f"B{b.id}: {b.method}{err}"
    if b.box is None:
        return f"B{b.id}: no consistent box"
    r = 100.0 * (b.outliers or 0) / b.n_measurements
    size = b.size or 0.0
    a = f"{size:.3g}" if size >= 0.01 else f"{size:.2g}"
    return f"B{b.id}: r = {r:.1f} %, {'a' if b.dim == 2 else 'v'} = {a} {unit}"


def _rectangle(
    lo: Sequence[float], hi: Sequence[float], axes: tuple[int, int], **style: Any
) -> Any:
    """The projection of box ``(lo, hi)`` on ``axes`` as a matplotlib ``Rectangle``."""
    from matplotlib.patches import Rectangle

    i, j = axes
    return Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], **style)


def _draw_view(
    ax: Any,
    result: MappingResult,
    axes: tuple[int, int],
    path: NDArray[np.float64],
    as_line: bool,
) -> None:
    """Draw one 2D view (axes ``(i, j)``) of the result into ``ax``."""
    from matplotlib.collections import PolyCollection

    i, j = axes
    names = "xyz"
    x0, x1, y0, y1 = _limits(result, axes, path)
    min_width = 3e-3 * max(x1 - x0, y1 - y0)
    if path.shape[1] > max(axes):
        if as_line:
            ax.plot(path[:, i], path[:, j], color="0.25", lw=0.8)
        else:
            ax.plot(path[:, i], path[:, j], ".", color="0.35", ms=1.5)
    for k, b in enumerate(result.beacons):
        colour = _COLOURS[k % len(_COLOURS)]
        lo, hi = _explored(b, axes, min_width)
        if lo.shape[0]:
            ax.add_collection(
                PolyCollection(
                    _rects(lo, hi, axes),
                    facecolors=colour,
                    edgecolors=colour,
                    alpha=0.06,
                    linewidths=0.3,
                ),
                autolim=False,
            )
        for c in b.clusters[1:] if isinstance(b, BeaconResult) else ():
            ax.add_patch(_rectangle(c.lo, c.hi, axes, fill=False, ec=colour, lw=1.0, ls="--"))
        if b.box is not None:
            lo_b, hi_b = b.box
            style = {"fill": True, "fc": colour, "alpha": 0.35, "ec": colour, "lw": 2.0}
            ax.add_patch(_rectangle(lo_b, hi_b, axes, **style))
            ax.add_patch(_rectangle(lo_b, hi_b, axes, fill=False, ec=colour, lw=1.8))
        point = _point(b)
        if point is not None:
            ax.plot(point[i], point[j], "x", color=colour, ms=9, mew=2.2, zorder=6)
        anchor = b.estimate or (b.truth if b.truth is not None else None)
        if anchor is not None:
            top = b.box[1][j] if b.box is not None else anchor[j]
            ax.annotate(
                _label(b),
                (anchor[i], top),
                xytext=(0, 8),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=9,
                color="black",
                bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": colour, "alpha": 0.9},
            )
    truths = [b.truth for b in result.beacons if b.truth is not None]
    if truths:
        t = np.asarray(truths)
        ax.plot(
            t[:, i], t[:, j], "o", color="red", ms=5, mec="darkred", label="true beacons", zorder=5
        )
    ax.set_xlabel(f"{names[i]} [m]")
    ax.set_ylabel(f"{names[j]} [m]")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, lw=0.3, alpha=0.5)


def _explored(
    b: BeaconOutcome, axes: tuple[int, int], min_width: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The explored boxes of ``b`` wide enough to be seen (smaller ones are sub-pixel)."""
    search = b.search if isinstance(b, BeaconResult) else None
    levels = search.explored if search is not None else []
    if not levels:
        return np.zeros((0, b.dim)), np.zeros((0, b.dim))
    lo = np.concatenate([level[0] for level in levels])
    hi = np.concatenate([level[1] for level in levels])
    i, j = axes
    wide = np.maximum(hi[:, i] - lo[:, i], hi[:, j] - lo[:, j]) >= min_width
    return lo[wide], hi[wide]


def _limits(
    result: MappingResult, axes: tuple[int, int], path: NDArray[np.float64]
) -> tuple[float, float, float, float]:
    """View limits: the path, the truths and the final boxes, with a 10 % margin."""
    pts = [path[:, list(axes)]] if path.shape[1] > max(axes) else []
    for b in result.beacons:
        if b.truth is not None:
            pts.append(np.asarray([b.truth])[:, list(axes)])
        if b.box is not None:
            pts.append(np.asarray(b.box)[:, list(axes)])
        point = _point(b)
        if point is not None:
            pts.append(np.asarray([point])[:, list(axes)])
    if not pts:
        return -1.0, 1.0, -1.0, 1.0
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.1 * max(float(np.max(hi - lo)), 1e-6)
    return lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad


def render(
    result: MappingResult,
    robot_positions: NDArray[np.float64],
    trajectory: NDArray[np.float64] | None = None,
) -> Any:
    """A matplotlib Figure of ``result`` (the caller saves or closes it)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    views: Sequence[tuple[tuple[int, int], str]] = (
        [((0, 1), "top view (x, y)"), ((0, 2), "side view (x, z)")]
        if result.dim == 3
        else [((0, 1), "")]
    )
    fig = Figure(figsize=(6.8 * len(views) + 2.6, 7.0), layout="constrained")
    axs = fig.subplots(1, len(views), squeeze=False)[0]
    path = trajectory if trajectory is not None else robot_positions
    draw_path = trajectory is not None
    for ax, (axes, title) in zip(axs, views, strict=True):
        _draw_view(ax, result, axes, path, draw_path)
        if title:
            ax.set_title(title, fontsize=11)
    opts = result.options
    tolerated = f"{100 * opts.settings.outlier_fraction:g} %"
    if opts.auto_outliers is not None:
        tolerated = f"auto (K = {opts.auto_outliers:g})"
    band = f", error bound ±{opts.error_bound:g} m" if opts.error_bound > 0 else ""
    if opts.model.extra_unknowns:
        band += ", scale s unknown"
    elif opts.range_scale is not None:
        band += f", ranges scaled by {opts.range_scale:g}"
    title = "Robot trajectory and final beacon boxes"
    if opts.method != "sosbox":
        title = f"Robot trajectory and beacon estimates ({opts.method}: x)"
    fig.suptitle(title, fontsize=13)
    size_name = "a = box area" if result.dim == 2 else "v = box volume"
    note = (
        f"r = % of ranges certified outliers, {size_name}\n"
        f"tolerated outliers {tolerated}{band}\nmin size {opts.settings.min_size:g}, "
        f"backend {opts.settings.backend}"
    )
    handles = [
        Line2D([], [], color="0.25", lw=0.8)
        if draw_path
        else Line2D([], [], color="0.35", marker=".", ls=""),
        Line2D([], [], color="red", marker="o", mec="darkred", ls=""),
        Patch(fc=_COLOURS[0], alpha=0.35, ec=_COLOURS[0], lw=2),
        Patch(fc="none", ec=_COLOURS[0], ls="--"),
        Patch(fc=_COLOURS[0], alpha=0.08, ec=_COLOURS[0], lw=0.3),
    ]
    labels = [
        "robot trajectory" if draw_path else "robot positions",
        "true beacons",
        "final box (best cluster)",
        "other clusters",
        "boxes explored",
    ]
    if not any(b.truth is not None for b in result.beacons):
        del handles[1], labels[1]
    legend = axs[-1].legend(
        handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9, framealpha=0.9
    )
    legend.set_title(note, prop={"size": 8.5})
    legend._legend_box.align = "left"
    return fig


def save_figure(
    fh: IO[bytes] | str | Path,
    result: MappingResult,
    robot_positions: NDArray[np.float64],
    trajectory: NDArray[np.float64] | None = None,
) -> None:
    """Render and write a PNG."""
    fig = render(result, robot_positions, trajectory)
    fig.savefig(fh, format="png", dpi=110, bbox_inches="tight", pad_inches=0.15)
