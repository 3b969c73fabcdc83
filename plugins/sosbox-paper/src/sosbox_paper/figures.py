"""The figures of the report: final boxes per scenario, the sweep, the estimates.

* :func:`box_figure`: the final boxes of one table run, like the paper's
  Figures 2-9 (drawn by :func:`sosbox_range.output.plot.render`);
* :func:`sweep_figure`: Figure 10, the position error of beacon 1 against the
  injected outlier fraction;
* :func:`estimates_figure`: Figure 11, every method's estimates at 20 %.

Each is written atomically as a PNG and returns its path.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from sosbox.plugin_api import write_atomically
from sosbox_paper.paper import NOISE_LABEL, STYLE

if TYPE_CHECKING:
    from sosbox_paper.runs import SweepPanel, TableRun
    from sosbox_range.mapping.results import BeaconOutcome

__all__ = ["box_figure", "estimates_figure", "sweep_figure"]


def _png(path: Path, fig: Any) -> Path:
    def write(fh: IO[bytes]) -> None:
        fig.savefig(fh, format="png", dpi=100, bbox_inches="tight", pad_inches=0.15)

    return write_atomically(path, write)


def _figure(*args: Any, **kwargs: Any) -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    return Figure(*args, **kwargs)


def box_figure(path: Path, run: TableRun) -> Path:
    """Final (and explored) boxes of one table run, like the paper's Figures 2-9."""
    from sosbox_range.output.plot import render

    fig = render(run.result, run.scenario.robot, run.scenario.trajectory)
    fig.suptitle(
        f"{run.scenario.name.replace('scenario', 'Scenario ')} ({NOISE_LABEL[run.noise]}, "
        f"{100 * run.fraction:g} % outliers tolerated): final beacon boxes",
        fontsize=13,
    )
    return _png(path, fig)


def sweep_figure(path: Path, panels: Sequence[SweepPanel]) -> Path:
    """Figure 10: position error of beacon 1 against the injected outlier fraction."""
    fig = _figure(figsize=(7.0 * len(panels), 5.2), layout="constrained")
    axs = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, panel in zip(axs, panels, strict=True):
        x = np.array([100 * p.fraction for p in panel.points])
        for method, (label, colour, marker) in STYLE.items():
            if method == "sosbox-fixed":
                label = f"sosbox, tolerated = {100 * panel.fixed:g} % (fixed)"
            errs = np.array([_err(p.results[method]) for p in panel.points])
            ax.plot(x, errs, color=colour, marker=marker, ms=6, lw=1.4, label=label, mfc=colour)
            if method.startswith("sosbox"):
                miss = np.array([p.results[method].contains_truth is False for p in panel.points])
                if miss.any():
                    ax.plot(x[miss], errs[miss], "x", color="black", ms=10, mew=2, zorder=6)
        ax.plot([], [], "x", color="black", ms=8, mew=2, label="sosbox box misses the truth")
        ax.set_yscale("log")
        ax.set_xlabel("injected outliers [% of each beacon's ranges]")
        ax.set_ylabel(f"position error of B1 (id {panel.beacon}) [m]")
        ax.set_title(f"({panel.name}) {_wrap(panel.title, 60)}", fontsize=10)
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle("Figure 10: position errors of beacon 1 for increasing outliers", fontsize=13)
    return _png(path, fig)


def _err(b: BeaconOutcome) -> float:
    return float("nan") if b.error is None else max(b.error, 1e-3)


def _wrap(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))


def estimates_figure(path: Path, panel: SweepPanel) -> Path:
    """Figure 11: every method's estimate of every beacon at 20 % outliers (zoomed)."""
    from matplotlib.patches import Rectangle

    snap = panel.snapshot
    ids = [b.id for b in snap["sosbox"].beacons]
    cols = 2
    rows = (len(ids) + cols - 1) // cols
    fig = _figure(figsize=(5.2 * cols + 2.5, 4.6 * rows), layout="constrained")
    axs = fig.subplots(rows, cols, squeeze=False).ravel()
    for k, (ax, bid) in enumerate(zip(axs, ids, strict=False)):
        sos = snap["sosbox"].beacon(bid)
        truth = np.asarray(sos.truth)
        pts = [truth]
        if sos.box is not None:
            lo, hi = np.asarray(sos.box[0]), np.asarray(sos.box[1])
            ax.add_patch(
                Rectangle(tuple(lo), *(hi - lo), fc="#1f77b4", alpha=0.25, ec="#1f77b4", lw=1.8)
            )
            pts += [lo, hi]
        for method, (label, colour, marker) in STYLE.items():
            if method == "sosbox-fixed":
                continue
            b = snap[method].beacon(bid)
            if b.estimate is None:
                continue
            est = np.asarray(b.estimate)
            pts.append(est)
            ax.plot(*est, marker=marker, color=colour, ms=8, ls="", label=label if k == 0 else None)
        ax.plot(*truth, "o", color="red", mec="darkred", ms=7, ls="", zorder=6)
        allp = np.asarray(pts)
        c = (allp.min(axis=0) + allp.max(axis=0)) / 2
        half = max(float(np.max(allp.max(axis=0) - allp.min(axis=0))) / 2 * 1.25, 0.5)
        ax.set_xlim(c[0] - half, c[0] + half)
        ax.set_ylim(c[1] - half, c[1] + half)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.set_title(f"B{k + 1} (id {bid})", fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    for ax in axs[len(ids) :]:
        ax.set_visible(False)
    handles, labels = axs[0].get_legend_handles_labels()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles += [
        Line2D([], [], marker="o", color="red", mec="darkred", ls=""),
        Patch(fc="#1f77b4", alpha=0.25, ec="#1f77b4"),
    ]
    labels += ["true beacon", "sosbox final box"]
    fig.legend(handles, labels, loc="outside right upper", fontsize=9)
    fig.suptitle(
        f"Figure 11 ({panel.name}): estimated beacon positions with 20 % outliers\n"
        f"{_wrap(panel.title, 90)}",
        fontsize=11,
    )
    return _png(path, fig)
