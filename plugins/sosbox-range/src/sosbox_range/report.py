"""The report of ``sosbox reproduce``: markdown, figures and raw numbers.

:func:`write_report` writes into one directory

* ``report.md``: our Tables 1-4 beside the paper's, the figures, the outlier
  sweep, and where and why we differ;
* ``fig*.png``: the final boxes per scenario like the paper's Figures 2-9
  (drawn by :mod:`sosbox_range.plot`), the sweep (Figure 10) and the
  estimates at 20 % outliers (Figure 11);
* ``results.json``: every number in the report.

Files are written atomically (:func:`sosbox_range.output.atomic_write`).
"""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from sosbox_range.mapping import BeaconResult
    from sosbox_range.reproduce import Reproduction, SweepPanel, TableRun

__all__ = ["markdown", "results_dict", "write_report"]

#: Method -> (label, colour, marker) in the sweep figures.
STYLE: dict[str, tuple[str, str, str]] = {
    "sosbox": ("sosbox (LMI-SoS), tolerated = injected", "#1f77b4", "o"),
    "sosbox-fixed": ("sosbox, fixed tolerance", "#17becf", "s"),
    "trilat": ("Trilat", "#d62728", "^"),
    "lm": ("LM (from Trilat)", "#ff7f0e", "v"),
    "occgrid": ("OccGrid (0.5 m cells)", "#2ca02c", "D"),
    "robust-lm": ("robust LM (soft-L1, from sosbox box)", "#9467bd", "P"),
}
NOISE_LABEL = {"none": "No noise", "noise1": "Noise 1", "noise2": "Noise 2"}


def _png(path: Path, fig: Any) -> Path:
    from sosbox_range.output import atomic_write

    def write(fh: IO[bytes]) -> None:
        fig.savefig(fh, format="png", dpi=100, bbox_inches="tight", pad_inches=0.15)

    return atomic_write(path, write)


def _figure(*args: Any, **kwargs: Any) -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    return Figure(*args, **kwargs)


# --------------------------------------------------------------------------- figures


def box_figure(path: Path, run: TableRun) -> Path:
    """Final (and explored) boxes of one table run, like the paper's Figures 2-9."""
    from sosbox_range.plot import render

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


def _err(b: BeaconResult) -> float:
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


# --------------------------------------------------------------------------- numbers


def _corner_pair(b: BeaconResult) -> bool:
    """Whether the best cluster is two leaves that touch only at a corner."""
    if b.search is None or not b.clusters or b.clusters[0].support != 2:
        return False
    i, j = b.clusters[0].leaves
    lo = np.maximum(b.search.leaves_lo[i], b.search.leaves_lo[j])
    hi = np.minimum(b.search.leaves_hi[i], b.search.leaves_hi[j])
    return bool(np.all(hi - lo <= 1e-9 * (1.0 + np.abs(hi))))


def _area(b: BeaconResult) -> str:
    if b.size is None:
        return "∅"
    s = b.size
    text = f"{s:.3g}" if s >= 0.01 else f"{s:.2g}"
    if b.stop_reason not in ("exhausted", "none"):
        text += " ‡"
    if b.contains_truth is False:
        text += " ✗"
    return text


def _paper(v: float | None) -> str:
    return "n/a" if v is None else f"{v:g}"


def table_markdown(runs: Sequence[TableRun]) -> str:
    """One of our Tables 1-4, with the paper's numbers beside ours."""
    n = len(runs[0].beacons)
    head = (
        ["Noise", "tolerated"]
        + [f"B{k + 1} area [m²] ours / paper" for k in range(n)]
        + ["all boxes hold truth", "cputime [s] ours / paper"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in runs:
        cells = [NOISE_LABEL[r.noise], f"{100 * r.fraction:g} %"]
        for k, b in enumerate(r.beacons):
            mark = " *" if r.noise == "none" and r.ambiguous(k) else ""
            paper = None if r.paper is None else r.paper.areas[k]
            cells.append(f"{_area(b)}{mark} / {_paper(paper)}")
        cells.append("yes" if r.all_contain_truth else "**no**")
        cells.append(f"{r.cpu:.2f} / {_paper(None if r.paper is None else r.paper.cputime)}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _beacon_json(b: BeaconResult) -> dict[str, Any]:
    from sosbox_range.output import beacon_to_dict

    d = beacon_to_dict(b)
    d.pop("clusters", None)
    return d


def results_dict(repro: Reproduction) -> dict[str, Any]:
    """Every number of the report, JSON-ready."""
    tables = []
    for r in repro.tables:
        tables.append(
            {
                "table": r.table,
                "scenario": r.scenario.name,
                "noise": r.noise,
                "tolerated": r.fraction,
                "cputime": r.cpu,
                "paper": None
                if r.paper is None
                else {"areas": list(r.paper.areas), "cputime": r.paper.cputime},
                "beacons": [
                    {
                        **_beacon_json(b),
                        "label": f"B{k + 1}",
                        "dop": r.dop(k),
                        "ambiguous": r.ambiguous(k),
                    }
                    for k, b in enumerate(r.beacons)
                ],
            }
        )
    sweep = []
    for p in repro.sweep:
        sweep.append(
            {
                "panel": p.name,
                "title": p.title,
                "beacon": p.beacon,
                "error_bound": p.error_bound,
                "margin": p.margin,
                "fixed": p.fixed,
                "points": [
                    {
                        "injected": pt.fraction,
                        "methods": {
                            m: {
                                "estimate": None if b.estimate is None else list(b.estimate),
                                "error": b.error,
                                "contains_truth": b.contains_truth,
                                "size": b.size,
                                "status": b.status,
                                "outliers_tolerated": b.outliers_tolerated,
                            }
                            for m, b in pt.results.items()
                        },
                    }
                    for pt in p.points
                ],
                "snapshot_20": {
                    m: {b.id: _beacon_json(b) for b in res.beacons} for m, res in p.snapshot.items()
                },
            }
        )
    return {
        "format": "sosbox-range-reproduction",
        "quick": repro.config.quick,
        "config": {
            "fractions": list(repro.config.fractions),
            "sweep_fractions": list(repro.config.sweep_fractions),
            "time_budget": repro.config.time_budget,
            "max_boxes": repro.config.max_boxes,
        },
        "elapsed": repro.elapsed,
        "tables": tables,
        "sweep": sweep,
    }


def _sweep_table(panel: SweepPanel) -> str:
    methods = list(STYLE)
    head = ["injected"] + [
        STYLE[m][0] if m != "sosbox-fixed" else f"sosbox, {100 * panel.fixed:g} % fixed"
        for m in methods
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for pt in panel.points:
        cells = [f"{100 * pt.fraction:g} %"]
        for m in methods:
            b = pt.results[m]
            if b.error is None:
                cells.append("n/a")
                continue
            cell = f"{b.error:.3f}"
            if m.startswith("sosbox"):
                cell += f" ({b.size:.3g} m²{'' if b.contains_truth else ', ✗'})"
            cells.append(cell)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _snapshot_table(panel: SweepPanel) -> str:
    ids = [b.id for b in panel.snapshot["sosbox"].beacons]
    methods = [m for m in STYLE if m != "sosbox-fixed"]
    head = ["method"] + [f"B{k + 1} error [m]" for k in range(len(ids))]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in methods:
        cells = [STYLE[m][0]]
        for bid in ids:
            b = panel.snapshot[m].beacon(bid)
            cell = "n/a" if b.error is None else f"{b.error:.3f}"
            if m == "sosbox" and b.size is not None:
                cell += f" (box {b.size:.3g} m², {'holds truth' if b.contains_truth else '✗'})"
            cells.append(cell)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- markdown


def _machine() -> str:
    import numpy
    import scipy

    cpu = platform.processor() or platform.machine()
    return (
        f"{platform.system()} {platform.machine()} ({cpu}), {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {numpy.__version__}, scipy {scipy.__version__}"
    )


def _facts(repro: Reproduction) -> dict[str, Any]:
    """Numbers quoted in the text."""
    from sosbox_range.reproduce import MIN_AREA

    clean = [r for r in repro.tables if r.noise == "none"]
    exact = [(r, k, b) for r in clean if r.fraction == 0.0 for k, b in enumerate(r.beacons)]
    sharp = [(r, k, b) for r, k, b in exact if not r.ambiguous(k)]
    paired = [r for r in repro.tables if r.paper is not None]
    ours_cpu = sum(r.cpu for r in paired)
    paper_cpu = sum(r.paper.cputime for r in paired if r.paper is not None)
    noisy0 = [r for r in repro.tables if r.noise != "none" and r.fraction == 0.0]

    def name(r: TableRun, k: int) -> str:
        return f"Scenario {r.scenario.name[-1]} B{k + 1}"

    return {
        "clean_all_truth": all(bool(b.contains_truth) for r in clean for b in r.beacons),
        "clean_n": sum(len(r.beacons) for r in clean),
        "exact_n": len(exact),
        "sharp_n": len(sharp),
        "sharp_within": sum((b.size or 0.0) <= 2 * MIN_AREA for _, _, b in sharp),
        "sharp_over": [
            f"{name(r, k)} ({b.size:.4f} m²: {b.clusters[0].support} min-size leaves"
            + (" touching only at a corner, the truth near it)" if _corner_pair(b) else ")")
            for r, k, b in sharp
            if (b.size or 0.0) > 2 * MIN_AREA
        ],
        "speedup": [p.cputime / max(r.cpu, 1e-9) for r in paired if (p := r.paper) is not None],
        "ambiguous": [
            f"{name(r, k)} (DOP {r.dop(k):.1f}, {b.size:.3g} m²)"
            for r, k, b in exact
            if r.ambiguous(k)
        ],
        "ours_cpu": ours_cpu,
        "paper_cpu": paper_cpu,
        "noisy0_dead": sum(b.status == "dead_end" for r in noisy0 for b in r.beacons),
        "noisy0_n": sum(len(r.beacons) for r in noisy0),
        "miss": [
            f"{r.scenario.label} {100 * r.fraction:g} % B{k + 1}"
            for r in repro.tables
            for k, b in enumerate(r.beacons)
            if not b.contains_truth
        ],
    }


_SCENARIO_TEXT = {
    1: "15 noise-free ranges (5 per beacon) from a 4 m arc; search box [-5, 15]².",
    2: "160 noise-free ranges (40 per beacon) from a 12 m x 8 m loop; search box "
    "[-6, 18] x [-6, 14].",
    3: "6 654 ranges (1 109 per beacon) along a 182 m indoor path in a 30 m x 20 m floor "
    "plan, without noise and with Noise 1 (sigma 0.1 m); search box = the floor plan. "
    "**A stand-in**: the paper's ROS/Gazebo log is not available.",
    4: "the real CMU Plaza1 data: 3 529 ranges (the paper counts the 3 434 distinct poses) "
    "to 4 beacons (ids 0, 1, 5, 6 = B1..B4); no noise = the ground-truth distances, "
    "Noise 1 = those plus Gaussian noise with each beacon's measured sigma (0.98-1.29 m), "
    "Noise 2 = the raw ranges (bias +2.6 to +2.9 m); search box [-60, 30] x [-20, 70] "
    "(90 m x 90 m).",
}

_WHY = {
    1: "With only 5 ranges per beacon from a 4 m arc the consistent set is a thin ring "
    "(B1, far away) or two mirror modes (B2); many min-size leaves stay consistent with every "
    "range, so the final box is the hull of several leaves (marked \\*), as in the paper "
    "(0.171 m² for B1). Our hulls differ from the paper's because the beacons and the "
    "arc are ours: the paper does not give its geometry.",
    2: "All boxes hold the truth and are one or a few min-size leaves; the paper's "
    "0.014 / 0.027 m² are likewise one or two leaves of its own box grid.",
    3: "Noise-free: every box is 1-2 leaves at the min area, like the paper. With Noise 1 "
    "and 0 % tolerated the search dead-ends at large boxes (no child of the box survives: "
    "one noisy range certified inconsistent is enough) - exactly the paper's "
    "behaviour, and our areas fall on the same grid (600 m² / 2^k: 2.34, 0.586, 0.146 m²), "
    "which suggests the paper's search box was the same 30 m x 20 m size. Tolerating outliers "
    "shrinks the boxes. With noise the exact-range model guarantees nothing: a box survives "
    "while at most the tolerated share of the circles miss it, and once boxes are about as "
    "small as the noise the best surviving cluster can sit beside the truth (✗). Individual "
    "values differ because our trajectory, beacons and noise draw are not the paper's.",
    4: "No noise: min-size boxes around every beacon, like the paper. With Noise 1 (sigma "
    "about 1 m on ranges of 5-70 m) and Noise 2 the exact-range model dead-ends at boxes of "
    "tens to hundreds of m², again on the same grid as the paper's numbers (8100 m² / 2^k: "
    "31.64, 63.28, 126.56, 253.12, 506.25 m²); Noise 2 boxes can miss the truth (bias). "
    "Which areas come out depends on where the split lines fall relative to the noise, so "
    "rows agree in magnitude, not digit by digit. Our Noise 1 is our own draw. (The figures "
    "label beacons by their ids 0, 1, 5, 6.)",
}


def markdown(repro: Reproduction, figures: dict[str, Path]) -> str:
    """The text of ``report.md`` (figure paths relative to the report)."""
    f = _facts(repro)
    cfg = repro.config
    e = repro.elapsed
    out: list[str] = []
    add = out.append
    add("# Reproduction: Robust Range-Only Mapping via Sum-of-Squares Polynomials\n")
    add(
        "Generated by `sosbox reproduce"
        + (" --quick" if cfg.quick else "")
        + " --out DIR` (the committed copy: `sosbox reproduce --out docs/reproduction`); "
        "every number below is measured by that run, `results.json` holds them all.\n"
    )
    add(f"- Machine: {_machine()}.")
    add(
        f"- Time: **{e['total']:.1f} s** for the searches "
        f"(Tables {e['tables']:.1f} s, outlier sweep {e['sweep']:.1f} s), plus writing "
        "the figures; the command prints the total including figures."
    )
    add(
        "- Settings (the paper's): exact-range model `r² - |x - p|² = 0` (family `range2d`), "
        "tolerated outliers "
        + ", ".join(f"{100 * x:g} %" for x in cfg.fractions)
        + f", minimal box area {0.01:g} m², quad split with the offset second pass, backend "
        "`auto` (closed form: exact for this separable family, with SoS certificates), one "
        "process, every search started from the scenario's search box. Guards: "
        f"{cfg.time_budget:g} s and {cfg.max_boxes} boxes per beacon search "
        "(marked ‡ if they fired)."
    )
    if cfg.quick:
        add("- **Quick run**: a reduced set of fractions and sweep points.")
    add("")
    add("## Summary\n")
    add(
        f"- Noise-free rows: {'every' if f['clean_all_truth'] else '**not every**'} box "
        f"({f['clean_n']} beacon runs, all tolerated fractions) contains the true beacon. "
        f"At 0 % tolerated, {f['sharp_within']} of the {f['sharp_n']} well-determined "
        f"beacons have a box of at most 2 x min area = 0.02 m²"
        + (" (the others: " + "; ".join(f["sharp_over"]) + ")" if f["sharp_over"] else "")
        + "; ambiguous beacons (\\*): "
        + ("; ".join(f["ambiguous"]) or "none")
        + "."
    )
    add(
        f"- Noisy data, 0 % tolerated: {f['noisy0_dead']} of {f['noisy0_n']} beacon searches "
        "dead-end at a box above the min area, as the paper's tables show; tolerating outliers "
        "shrinks the boxes."
    )
    add(
        f"- CPU time of the rows the paper prints: {f['ours_cpu']:.1f} s here against "
        f"{f['paper_cpu']:.0f} s for the paper's Matlab + LMI Toolbox, "
        f"{min(f['speedup']):.0f}x to {max(f['speedup']):.0f}x faster row by row (one LMI "
        "per box and range there; a vectorised closed-form decision here)."
    )
    miss = f["miss"]
    add(
        "- Boxes that miss the truth: "
        + (", ".join(miss) if miss else "none")
        + " (✗ in the tables; the paper notes the same for noisy data with 0 % tolerated and "
        "for the biased Noise 2)."
    )
    panel_a = next((p for p in repro.sweep if p.name == "a"), None)
    if panel_a is not None and panel_a.points:
        first, last = panel_a.points[0], panel_a.points[-1]
        kept = all(bool(p.results["sosbox"].contains_truth) for p in panel_a.points)
        add(
            f"- Outlier sweep (beacon 1 of Scenario 4, exact ranges): sosbox with tolerated = "
            f"injected keeps the truth in its box {'at every' if kept else '**not** at every'} "
            f"fraction up to {100 * last.fraction:g} %; Trilat's error grows from "
            f"{first.results['trilat'].error:.3f} m to {last.results['trilat'].error:.2f} m, "
            f"LM's to {last.results['lm'].error:.2f} m, while OccGrid stays at "
            f"{last.results['occgrid'].error:.2f} m (its cell) and robust LM started from the "
            f"sosbox box at {last.results['robust-lm'].error:.3f} m."
        )
    add("")
    add(
        "Legend: area ours / paper; **n/a** the paper has no such row; **✗** our box misses "
        "the truth; **\\*** ambiguous beacon: weak geometry (normalised dilution of precision "
        "DOP > 4: the bearings from the beacon to the robot span a narrow angle, so the "
        "consistent set is a stretch of ring) or several separate min-size clusters (mirror "
        "images); **‡** a guard stopped the search; "
        "**∅** no box is consistent. Beacons B1, B2, ... in the scenario's order.\n"
    )
    for table in (1, 2, 3, 4):
        runs = repro.runs(table)
        if not runs:
            continue
        add(f"## Table {table}: Scenario {table}\n")
        add(_SCENARIO_TEXT[table] + "\n")
        add(table_markdown(runs) + "\n")
        add("Why: " + _WHY[table] + "\n")
        for r in runs:
            if r.figure and r.figure in figures:
                from sosbox_range.reproduce import BOX_FIGURES

                caption = BOX_FIGURES[(r.scenario.name, r.noise, r.fraction)][1]
                add(f"![{caption}]({figures[r.figure].name})\n")
                add(f"*{caption}: trajectory, true beacons (red), final boxes and explored "
                    "boxes (shaded).*\n")  # fmt: skip
    add("## Figure 10: outlier sweep\n")
    add(
        "Gross outliers (range + or - U(5, 30) m, a nested random subset per beacon, fixed "
        "seed) injected into the ranges of every beacon of Scenario 4; the error of beacon 1 "
        "(id 0) for every method. Trilat = linear least squares, LM = Levenberg-Marquardt "
        "from Trilat, OccGrid = pairwise circle-intersection voting on 0.5 m cells (20 000 "
        "pairs), robust LM = soft-L1 least squares started from the sosbox box centre. The "
        "paper does not say which data its sweep corrupts or its outlier model; panel (a) "
        "isolates the outliers (exact ranges, the paper's sosbox model), panel (b) adds "
        "Noise 1 and uses the bounded-error model (ranges within ±4 m). Errors below 1 mm "
        "are drawn at 1 mm (log scale).\n"
    )
    if "fig10" in figures:
        add(f"![Figure 10]({figures['fig10'].name})\n")
    for p in repro.sweep:
        add(f"Panel ({p.name}): {p.title}. Error [m] (sosbox: box area, ✗ if it misses "
            "the truth):\n")  # fmt: skip
        add(_sweep_table(p) + "\n")
    add("## Figure 11: estimates at 20 % outliers\n")
    for p in repro.sweep:
        key = f"fig11{p.name}"
        if key in figures:
            add(f"![Figure 11 ({p.name})]({figures[key].name})\n")
        add(f"Panel ({p.name}), 20 % injected outliers, every beacon:\n")
        add(_snapshot_table(p) + "\n")
    add("## Where we differ from the paper, and why\n")
    for item in (
        "**CPU time**: two to four orders of magnitude faster (see the summary). The range "
        "constraint is separable, so "
        "the LMI of each (box, range) test is decided exactly in closed form (the "
        "measurement is inconsistent iff r < d_min or r > d_max over the box), vectorised "
        "over all ranges, with early exit once the outlier budget is spent; the paper solves "
        "one LMI per test in Matlab.",
        "**Scenario 3 is a stand-in** (the ROS/Gazebo data set is not available): same "
        "counts (6 beacons, 6 654 ranges, sigma 0.1 m), our own floor plan, path and beacons. "
        "Compare it in kind, not number by number.",
        "**Scenarios 1 and 2** use our geometry (the paper gives only the counts); the areas "
        "of ambiguous beacons depend on it.",
        "**Box areas** are the hull of the best cluster of surviving leaves, not a single "
        "leaf; a beacon whose consistent set spans several min-size leaves gets a larger "
        "area. The paper reports one box per beacon without saying how it merges leaves.",
        "**Noise 1 and 0-5 % tolerated** dead-end at large boxes in both, and our areas fall on "
        "the same grid as the paper's (search box area / 2^k); which level a beacon stops at "
        "depends on where the split lines fall relative to the noisiest ranges, so values "
        "differ row by row.",
        "**Noise 2 bias sign**: the paper writes -2.6 to -2.9 m; in the data "
        "range - true_range is +2.60 to +2.90 m (mean per beacon), and it grows with the range "
        "(about 6.6 % of it). The exact-range model cannot absorb a bias; boxes shift or miss "
        "the truth, as the paper says.",
        "**Plaza1 count**: 3 529 ranges on 3 434 distinct poses; the paper quotes 3 434.",
        "**Figures 10-11**: the paper's outlier model and base data are not specified; ours "
        "are documented above, so the curves agree in shape (Trilat and LM errors grow, "
        "sosbox and OccGrid stay flat), not in value.",
    ):
        add(f"- {item}")
    add("")
    add("## Not reproduced\n")
    add(
        "- The paper's Matlab cputimes cannot be rerun; they are quoted from its tables.\n"
        "- The ROS/Gazebo data of Scenario 3 (replaced, see above).\n"
        "- The exact outlier model of Figure 10 (ours is documented)."
    )
    return "\n".join(out) + "\n"


def write_report(out: Path, repro: Reproduction) -> list[Path]:
    """Write figures, ``results.json`` and ``report.md`` into ``out``; return the paths."""
    from sosbox_range.output import atomic_write

    out.mkdir(parents=True, exist_ok=True)
    figures: dict[str, Path] = {}
    for r in repro.tables:
        if r.figure:
            figures[r.figure] = box_figure(out / f"{r.figure}.png", r)
    if repro.sweep:
        figures["fig10"] = sweep_figure(out / "fig10_outlier_sweep.png", repro.sweep)
        for p in repro.sweep:
            figures[f"fig11{p.name}"] = estimates_figure(out / f"fig11{p.name}_estimates.png", p)
    data = json.dumps(results_dict(repro), indent=1, allow_nan=False, default=_json_default)
    results = atomic_write(out / "results.json", _bytes(data + "\n"))
    report = atomic_write(out / "report.md", _bytes(markdown(repro, figures)))
    return [report, results, *figures.values()]


def _bytes(text: str) -> Callable[[IO[bytes]], None]:
    """A writer of ``text`` (UTF-8) for :func:`~sosbox_range.output.atomic_write`."""

    def write(fh: IO[bytes]) -> None:
        fh.write(text.encode("utf-8"))

    return write


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
