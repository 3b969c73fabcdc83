"""The ``sosbox locate --plot`` figure: the tube of boxes, the paths, the beacons, a zoom strip.

Drawn from the JSON document alone
(:func:`~sosbox_range.output.locate_document.locate_document`).  The overview
draws every epoch's box after the tube (one light PolyCollection, so thousands
of boxes cost little), the estimate path, the true positions at the epochs
(``--truth``), and the beacons: a point each, and the box of a beacon given
as a ``sosbox map`` result.  Below it, a strip of up to :data:`ZOOMS` panels,
each on :data:`ZOOM_EPOCHS` consecutive epochs with a box, spread along the
estimate path (:func:`zoom_groups`; marked ``Z1`` ... on the overview): their
boxes outlined one colour each, their estimates and true positions, at a
readable scale with a scale bar.

matplotlib (the ``plot`` extra) is imported only here, when drawing; the
Agg canvas needs no display.  PNG, SVG and PDF come out byte-identical for
identical documents (no dates, salted SVG ids).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import ConfigError
from sosbox_range.output.plot_parts import box_quads, colour, scale_bar

__all__ = [
    "FORMATS",
    "PLOT_SUFFIXES",
    "ZOOMS",
    "ZOOM_EPOCHS",
    "check_plotting",
    "render_locate_figure",
    "save_locate_figure",
    "zoom_groups",
]

#: The figure formats, and the suffixes of ``--plot`` naming them.
FORMATS = ("png", "svg", "pdf")
PLOT_SUFFIXES = tuple(f".{f}" for f in FORMATS)

#: Panels of the zoom strip, and consecutive epochs (with a box) per panel.
ZOOMS = 4
ZOOM_EPOCHS = 4

#: Metadata that would differ between two runs (dates), left out of the files.
_METADATA: dict[str, dict[str, Any]] = {
    "png": {"Software": None},
    "svg": {"Date": None},
    "pdf": {"CreationDate": None},
}

FloatArray = NDArray[np.float64]

_TUBE = "#1f77b4"
_ESTIMATE = "black"
_TRUTH = "#d62728"


def check_plotting() -> None:
    """Refuse ``--plot`` when matplotlib is missing (one line, before any work).

    Raises
    ------
    ConfigError
        matplotlib is not installed.
    """
    if importlib.util.find_spec("matplotlib") is None:
        raise ConfigError(
            "--plot needs matplotlib, which is not installed: pip install 'sosbox[plot]'"
        )


def _boxes(epochs: Sequence[dict[str, Any]]) -> tuple[FloatArray, FloatArray, list[int]]:
    """``lo``, ``hi`` (n x 2) of the epochs with a box, and their indices."""
    with_box = [k for k, e in enumerate(epochs) if e["box"] is not None]
    lo = np.array([epochs[k]["box"]["lo"][:2] for k in with_box], dtype=float).reshape(-1, 2)
    hi = np.array([epochs[k]["box"]["hi"][:2] for k in with_box], dtype=float).reshape(-1, 2)
    return lo, hi, with_box


def _points(epochs: Sequence[dict[str, Any]], key: str) -> FloatArray:
    """The ``key`` points (estimate, truth) of the epochs, NaN where there is none."""
    return np.array(
        [e[key][:2] if e.get(key) is not None else (np.nan, np.nan) for e in epochs], dtype=float
    ).reshape(-1, 2)


def zoom_groups(path: FloatArray, zooms: int = ZOOMS, size: int = ZOOM_EPOCHS) -> list[range]:
    """Up to ``zooms`` runs of ``size`` consecutive points of ``path`` (n x 2, NaN where an
    epoch has no estimate), spread evenly along it, none overlapping.

    The ``k``-th run is centred where the path's length (its finite steps summed)
    reaches ``(k + 1/2) / zooms`` of the whole, so a robot that stands still for
    a while does not get two zooms on one spot; a path of no length is spread by
    index.  Runs that would overlap are pushed apart, as little as they must.
    """
    n = path.shape[0]
    size = min(size, n)
    count = min(zooms, n // size) if size else 0
    if count == 0:
        return []
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1) if n > 1 else np.zeros(0)
    along = np.concatenate([[0.0], np.cumsum(np.where(np.isfinite(steps), steps, 0.0))])
    targets = (np.arange(count) + 0.5) / count
    if along[-1] > 0:
        centres = np.searchsorted(along, targets * along[-1])
    else:
        centres = np.floor(targets * n).astype(int)
    starts = [int(np.clip(c - size // 2, 0, n - size)) for c in centres]
    for k in range(1, count):  # push overlapping runs along ...
        starts[k] = max(starts[k], starts[k - 1] + size)
    starts[-1] = min(starts[-1], n - size)
    for k in range(count - 2, -1, -1):  # ... and back from the end (count * size <= n)
        starts[k] = min(starts[k], starts[k + 1] - size)
    return [range(s, s + size) for s in starts]


def _bounds(parts: Sequence[FloatArray]) -> tuple[FloatArray, FloatArray] | None:
    """The lower and upper corners of the finite points of ``parts`` (None: there are none)."""
    finite = [p[np.all(np.isfinite(p), axis=1)] for p in parts if p.size]
    pts = np.concatenate(finite) if finite else np.zeros((0, 2))
    return (pts.min(axis=0), pts.max(axis=0)) if pts.size else None


def _extent(parts: Sequence[FloatArray]) -> tuple[float, float, float, float]:
    """Axis limits holding ``parts``, with a 6 % margin."""
    corners = _bounds(parts)
    if corners is None:
        return -1.0, 1.0, -1.0, 1.0
    lo, hi = corners
    pad = 0.06 * max(float(np.max(hi - lo)), 1e-6)
    return lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad


def _draw_beacons(ax: Any, beacons: Sequence[dict[str, Any]]) -> None:
    from matplotlib.patches import Rectangle

    for b in beacons:
        x, y = b["position"][:2]
        if b.get("box") is not None:
            (x0, y0), (x1, y1) = b["box"]["lo"][:2], b["box"]["hi"][:2]
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="0.2", lw=1.0))
        ax.plot(x, y, "^", color="0.2", mec="white", mew=0.5, ms=7, zorder=6)
        ax.annotate(str(b["id"]), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=7.5)


def _draw_overview(ax: Any, doc: dict[str, Any], groups: list[list[int]]) -> None:
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Rectangle

    epochs = doc["epochs"]
    lo, hi, _ = _boxes(epochs)
    est, truth = _points(epochs, "estimate"), _points(epochs, "truth")
    if lo.shape[0]:
        quads = box_quads(lo, hi, (0, 1))
        ax.add_collection(
            PolyCollection(quads, fc=_TUBE, ec=_TUBE, alpha=0.12, lw=0.3, zorder=2),
            autolim=False,
        )
    ax.plot(truth[:, 0], truth[:, 1], color=_TRUTH, lw=0.9, ls="--", zorder=4)
    ax.plot(est[:, 0], est[:, 1], color=_ESTIMATE, lw=0.8, zorder=5)
    _draw_beacons(ax, doc["beacons"])
    beacon_pts = [np.array([b["position"][:2] for b in doc["beacons"]], dtype=float).reshape(-1, 2)]
    x0, x1, y0, y1 = _extent([lo, hi, est, truth, *beacon_pts])
    for n, group in enumerate(groups, 1):
        zlo, zhi = _group_window(epochs, group)
        (x, y), (w, h) = zlo.tolist(), (zhi - zlo).tolist()
        ax.add_patch(Rectangle((x, y), w, h, fill=False, ec="0.35", lw=0.8, zorder=7))
        ax.annotate(f"Z{n}", (x + w, y + h), xytext=(2, 2), textcoords="offset points", fontsize=8)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    scale_bar(ax, x1 - x0, loc="lower left")


def _group_window(
    epochs: Sequence[dict[str, Any]], group: list[int]
) -> tuple[FloatArray, FloatArray]:
    """A square around the group's boxes, estimates and truths (side 1.15 x their extent)."""
    chosen = [epochs[k] for k in group]
    lo, hi, _ = _boxes(chosen)
    corners = _bounds([lo, hi, _points(chosen, "estimate"), _points(chosen, "truth")])
    assert corners is not None  # the group's epochs have boxes
    mid = (corners[0] + corners[1]) / 2
    half = max(0.575 * float(np.max(corners[1] - corners[0])), 0.05)
    return mid - half, mid + half


def _draw_zoom(ax: Any, epochs: Sequence[dict[str, Any]], group: list[int], n: int) -> None:
    from matplotlib.patches import Rectangle

    chosen = [epochs[k] for k in group]
    for m, e in enumerate(chosen):
        c = colour(m)
        (x0, y0), (x1, y1) = e["box"]["lo"][:2], e["box"]["hi"][:2]
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fc=c, alpha=0.12, ec="none"))
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec=c, lw=1.2))
        if e["estimate"] is not None:
            ax.plot(*e["estimate"][:2], "o", color=c, mec=_ESTIMATE, mew=0.6, ms=4.5, zorder=6)
        if e.get("truth") is not None:
            ax.plot(*e["truth"][:2], "x", color=_TRUTH, ms=5, mew=1.3, zorder=7)
    est, truth = _points(chosen, "estimate"), _points(chosen, "truth")
    ax.plot(est[:, 0], est[:, 1], color=_ESTIMATE, lw=0.7, zorder=5)
    ax.plot(truth[:, 0], truth[:, 1], color=_TRUTH, lw=0.7, ls="--", zorder=5)
    lo, hi = _group_window(epochs, group)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xticks([])
    ax.set_yticks([])
    scale_bar(ax, float(hi[0] - lo[0]))
    t0, t1 = chosen[0]["t"], chosen[-1]["t"]
    areas = [e["area"] for e in chosen]
    ax.set_title(
        f"Z{n}: t {t0:.6g} to {t1:.6g} s\n{len(chosen)} epochs, box {min(areas):.3g} to "
        f"{max(areas):.3g} m²",
        fontsize=7.5,
        loc="left",
    )


def _legend(fig: Any, doc: dict[str, Any]) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    entries: list[tuple[Any, str]] = [
        (Patch(fc=_TUBE, alpha=0.3, ec=_TUBE, lw=0.5), "box per epoch (after the tube)"),
        (Line2D([], [], color=_ESTIMATE, lw=0.8), "estimate path"),
        (Line2D([], [], color=_TRUTH, lw=0.9, ls="--", marker="x", ms=5), "truth at the epochs"),
        (Line2D([], [], color="0.2", marker="^", ls="", ms=7), "beacon"),
    ]
    if "evaluation" not in doc and not any("truth" in e for e in doc["epochs"]):
        del entries[2]
    s = doc["settings"]
    note = f"error bound ±{s['error_bound']:g} m; {s['motion']}; window ±{s['window']:g} s"
    legend = fig.legend(
        [h for h, _ in entries],
        [label for _, label in entries],
        loc="outside lower center",
        ncols=len(entries),
        fontsize=8.5,
        frameon=False,
        title=note,
        title_fontsize=8,
    )
    legend.set_gid("legend")


def _title(doc: dict[str, Any]) -> str:
    epochs = doc["epochs"]
    boxed = sum(e["box"] is not None for e in epochs)
    title = f"Robot located at {len(epochs)} epochs ({boxed} with a box)"
    ev = doc.get("evaluation")
    if ev is not None and ev.get("contained_fraction") is not None:
        title += f"; {ev['contained']} of {ev['epochs']} hold the truth, ATE {ev['ate']:.3g} m"
    return title


def render_locate_figure(doc: dict[str, Any]) -> Any:
    """A matplotlib Figure of the ``sosbox locate`` document ``doc`` (the caller saves it)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    epochs = doc["epochs"]
    with_box = _boxes(epochs)[2]
    path = _points([epochs[k] for k in with_box], "estimate")
    groups = [[with_box[m] for m in g] for g in zoom_groups(path)]
    cols = max(len(groups), 1)
    fig = Figure(figsize=(10.0, 9.6 if groups else 7.4), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2 if groups else 1, 1, height_ratios=[3.2, 1.25] if groups else [1])
    overview = fig.add_subplot(grid[0], gid="overview")
    _draw_overview(overview, doc, groups)
    if groups:
        strip = grid[1].subgridspec(1, cols)
        for n, group in enumerate(groups, 1):
            _draw_zoom(fig.add_subplot(strip[0, n - 1], gid=f"zoom-{n}"), epochs, group, n)
    fig.suptitle(_title(doc), fontsize=11)
    _legend(fig, doc)
    return fig


def save_locate_figure(
    fh: IO[bytes] | str | Path, doc: dict[str, Any], *, fmt: str = "png"
) -> None:
    """Render ``doc`` and write it as ``fmt`` (one of :data:`FORMATS`), reproducibly.

    Raises
    ------
    ValueError
        An unknown ``fmt``.
    """
    if fmt not in FORMATS:
        raise ValueError(f"unknown figure format {fmt!r}; choose from {', '.join(FORMATS)}")
    import matplotlib

    with matplotlib.rc_context({"svg.hashsalt": "sosbox", "svg.fonttype": "none"}):
        fig = render_locate_figure(doc)
        fig.savefig(
            fh, format=fmt, dpi=110, bbox_inches="tight", pad_inches=0.12, metadata=_METADATA[fmt]
        )
