"""The map figure: an overview of the whole map and a zoom on every beacon.

The overview (2D: one panel; 3D: a top view (x, y) over a side view (x, z))
draws the robot path, the final box of every beacon with a marker at its centre
(so a box of 1 m² stays visible on a 90 m map), the true beacons and a tag with
each beacon's id, placed inside the axes clear of the other tags.  Beside it, a
zoom per beacon (3D: top and side) shows at a readable scale, with its own
scale bar, the leaves of its best cluster, its box and centre, its other
clusters and its truth; its title gives the id, the box size, the error to the
truth and the outlier counts (see :func:`sosbox_range.output.plot_parts.zoom_title`).
The boxes the search explored are drawn only when asked for.

Rendering uses matplotlib's Agg canvas (no display needed), imported only
here; PNG, SVG and PDF come out byte-identical for identical results.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from sosbox_range.mapping.results import MappingResult
from sosbox_range.output.plot_parts import (
    colour,
    draw_overview,
    draw_zoom,
    explored_boxes,
    place_tags,
    scale_bar,
    zoom_title,
)

__all__ = ["FORMATS", "render", "save_figure"]

#: The figure formats :func:`save_figure` writes.
FORMATS = ("png", "svg", "pdf")

#: Side of one zoom panel and width of the overview (inches).
_PANEL = 2.5
_OVERVIEW = 6.6

#: Metadata that would differ between two runs (dates), left out of the files.
_METADATA: dict[str, dict[str, Any]] = {
    "png": {"Software": None},
    "svg": {"Date": None},
    "pdf": {"CreationDate": None},
}


def _note(result: MappingResult) -> str:
    """The settings line under the legend."""
    opts = result.options
    tolerated = f"{100 * opts.settings.outlier_fraction:g} %"
    if opts.auto_outliers is not None:
        tolerated = f"auto (K = {opts.auto_outliers:g})"
    band = f", error bound ±{opts.error_bound:g} m" if opts.error_bound > 0 else ""
    if opts.model.extra_unknowns:
        band += ", scale s unknown"
    elif opts.range_scale is not None:
        band += f", ranges scaled by {opts.range_scale:g}"
    return (
        f"outliers tolerated: {tolerated}{band}; min size {opts.settings.min_size:g}; "
        f"backend {opts.settings.backend}.  Zoom titles: box size, error to the truth, "
        "ranges certified outliers (everywhere in the box) and tolerated"
    )


def _legend(fig: Any, result: MappingResult, draw_line: bool, explored: bool) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    c = colour(0)
    path = (
        Line2D([], [], color="0.45", lw=0.6)
        if draw_line
        else Line2D([], [], color="0.45", marker=".", ls="")
    )
    entries: list[tuple[Any, str]] = [
        (path, "robot trajectory" if draw_line else "robot positions"),
        (Line2D([], [], color="red", marker="o", mec="darkred", ls=""), "true beacon"),
        (Patch(fc="none", ec=c, lw=1.6), "final box (best cluster)"),
        (Patch(fc=c, alpha=0.35, ec="none"), "its leaves"),
        (Line2D([], [], color="black", marker="+", ls="", mew=1.2), "box centre"),
        (Patch(fc="none", ec=c, ls="--"), "other clusters"),
    ]
    if explored:
        entries.append((Patch(fc=c, alpha=0.1, ec=c, lw=0.3), "boxes explored"))
    if result.options.method != "sosbox":  # point estimates: no leaves, no clusters
        marker = Line2D([], [], color="black", marker="x", ls="")
        entries = [*entries[:2], (marker, f"{result.options.method} estimate")]
    if not any(b.truth is not None for b in result.beacons):
        del entries[1]
    legend = fig.legend(
        [h for h, _ in entries],
        [label for _, label in entries],
        loc="outside lower center",
        ncols=len(entries),
        fontsize=8.5,
        frameon=False,
        title=_note(result),
        title_fontsize=8,
    )
    legend.set_gid("legend")


def render(
    result: MappingResult,
    robot_positions: NDArray[np.float64],
    trajectory: NDArray[np.float64] | None = None,
    *,
    show_explored: bool | None = None,
) -> Any:
    """A matplotlib Figure of ``result`` (the caller saves or discards it).

    ``show_explored`` draws the boxes each search evaluated (faint, in the
    overview and the zooms); None draws them when the searches recorded them
    (``Settings.record_explored``).  The zooms draw the leaves of the best
    clusters when the results keep their search (``keep_search``).
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    beacons = result.beacons
    explored = (
        any(explored_boxes(b)[0].shape[0] for b in beacons)
        if show_explored is None
        else show_explored
    )
    three = result.dim == 3
    cols = max(1, math.ceil(math.sqrt(len(beacons))))
    rows = max(1, math.ceil(len(beacons) / cols))
    panel_rows = rows * (2 if three else 1)
    height = max(_OVERVIEW * (1.25 if three else 0.95), panel_rows * (_PANEL + 0.45))
    fig = Figure(figsize=(_OVERVIEW + cols * _PANEL, height + 0.9), layout="constrained")
    canvas = FigureCanvasAgg(fig)
    outer = fig.add_gridspec(1, 2, width_ratios=[_OVERVIEW, cols * _PANEL])
    views = [((0, 1), "top view (x, y)"), ((0, 2), "side view (x, z)")] if three else [((0, 1), "")]
    left = outer[0].subgridspec(len(views), 1, height_ratios=[3, 1] if three else [1])
    path = trajectory if trajectory is not None else robot_positions
    draw_line = trajectory is not None
    names = "xyz"
    overviews = []
    for row, (axes, title) in enumerate(views):
        ax = fig.add_subplot(left[row], gid=f"overview-{names[axes[0]]}{names[axes[1]]}")
        draw_overview(ax, beacons, axes, path, draw_line, explored)
        ax.set_xlabel(f"{names[axes[0]]} [m]")
        ax.set_ylabel(f"{names[axes[1]]} [m]")
        x0, x1, y0, y1 = ax.get_xlim() + ax.get_ylim()
        if axes[1] < 2 or (y1 - y0) >= (x1 - x0) / 3:
            ax.set_aspect("equal", adjustable="box")
        else:  # a flat side view: z is stretched to stay readable
            title += ", z stretched"
        if title:
            ax.set_title(title, fontsize=10)
        scale_bar(ax, x1 - x0, loc="lower left")
        overviews.append((ax, axes))
    zooms = outer[1].subgridspec(panel_rows, cols)
    for k, b in enumerate(beacons):
        r, c = divmod(k, cols)
        for v, (axes, _) in enumerate(views):
            gid = f"zoom-{b.id}-{names[axes[0]]}{names[axes[1]]}"
            ax = fig.add_subplot(zooms[r * len(views) + v, c], gid=gid)
            draw_zoom(ax, b, k, axes, explored)
            if v == 0:
                ax.set_title(zoom_title(b), fontsize=7.5, loc="left")
            if three:
                ax.text(
                    0.03,
                    0.97,
                    f"{names[axes[0]]}, {names[axes[1]]}",
                    fontsize=7,
                    ha="left",
                    va="top",
                    transform=ax.transAxes,
                )
    title = "Robot trajectory and final beacon boxes"
    if result.options.method != "sosbox":
        title = f"Robot trajectory and beacon estimates ({result.options.method})"
    fig.suptitle(title, fontsize=12)
    _legend(fig, result, draw_line, explored)
    fig.draw_without_rendering()  # settle the layout before the tags are measured
    renderer = canvas.get_renderer()  # type: ignore[no-untyped-call]
    for ax, axes in overviews:
        place_tags(ax, beacons, axes, renderer)
    return fig


def save_figure(
    fh: IO[bytes] | str | Path,
    result: MappingResult,
    robot_positions: NDArray[np.float64],
    trajectory: NDArray[np.float64] | None = None,
    *,
    fmt: str = "png",
    show_explored: bool | None = None,
) -> None:
    """Render ``result`` and write it as ``fmt`` (one of :data:`FORMATS`).

    Dates and the software version are left out of the metadata and SVG ids
    are salted with a constant, so identical results give identical bytes.
    SVG keeps its text as text (searchable, editable).
    """
    if fmt not in FORMATS:
        raise ValueError(f"unknown figure format {fmt!r}; choose from {', '.join(FORMATS)}")
    import matplotlib

    with matplotlib.rc_context({"svg.hashsalt": "sosbox", "svg.fonttype": "none"}):
        fig = render(result, robot_positions, trajectory, show_explored=show_explored)
        fig.savefig(
            fh,
            format=fmt,
            dpi=110,
            bbox_inches="tight",
            pad_inches=0.12,
            metadata=_METADATA[fmt],
        )
