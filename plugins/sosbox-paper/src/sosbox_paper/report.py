"""The report of ``sosbox reproduce``: markdown, figures and raw numbers.

:func:`write_report` writes into one directory

* ``report.md``: our Tables 1-4 beside the paper's, the figures, the outlier
  sweep, and where and why we differ.  The prose is the template
  ``templates/report.md`` (:class:`string.Template`); :func:`markdown` fills
  in the measured numbers, the tables (:mod:`sosbox_paper.tables`) and the
  figure links;
* ``fig*.png``: the figures of :mod:`sosbox_paper.figures`;
* ``results.json``: every number in the report (:mod:`sosbox_paper.results`).

Files are written atomically (:func:`sosbox.plugin_api.write_atomically`).
"""

from __future__ import annotations

import os
import platform
from importlib import resources
from pathlib import Path
from string import Template
from typing import TYPE_CHECKING, Any

from sosbox.plugin_api import dumps, write_atomically
from sosbox_paper.figures import box_figure, estimates_figure, sweep_figure
from sosbox_paper.paper import BOX_FIGURES, MIN_AREA
from sosbox_paper.results import results_dict
from sosbox_paper.tables import corner_pair, snapshot_table, sweep_table, table_markdown

if TYPE_CHECKING:
    from sosbox_paper.runs import Reproduction, SweepPanel, TableRun

__all__ = ["markdown", "template", "write_report"]


def template(name: str) -> Template:
    """The report template ``templates/<name>.md`` shipped with the package."""
    path = resources.files("sosbox_paper") / "templates" / f"{name}.md"
    return Template(path.read_text(encoding="utf-8"))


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
            + (" touching only at a corner, the truth near it)" if corner_pair(b) else ")")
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


def _figures(runs: list[TableRun], figures: dict[str, Path]) -> str:
    """The box figures of one table, each with its caption."""
    blocks = []
    for r in runs:
        if r.figure and r.figure in figures:
            caption = BOX_FIGURES[(r.scenario.name, r.noise, r.fraction)][1]
            blocks.append(
                f"![{caption}]({figures[r.figure].name})\n\n*{caption}: trajectory, true "
                "beacons (red), final boxes and explored boxes (shaded).*"
            )
    return "\n\n".join(blocks)


def _sweep_summary(repro: Reproduction) -> str:
    """The summary line of sweep panel (a), or nothing without it."""
    panel = next((p for p in repro.sweep if p.name == "a"), None)
    if panel is None or not panel.points:
        return ""
    first, last = panel.points[0], panel.points[-1]

    def error(point: Any, method: str, digits: int) -> str:
        return f"{point.results[method].error:.{digits}f}"

    kept = all(bool(p.results["sosbox"].contains_truth) for p in panel.points)
    line = template("sweep_summary").substitute(
        kept="at every" if kept else "**not** at every",
        last=f"{100 * last.fraction:g}",
        trilat_first=error(first, "trilat", 3),
        trilat_last=error(last, "trilat", 2),
        lm_last=error(last, "lm", 2),
        occgrid_last=error(last, "occgrid", 2),
        robust_last=error(last, "robust-lm", 3),
    )
    return "\n" + line.rstrip("\n")


def _sweep_panel(panel: SweepPanel) -> str:
    return (
        f"Panel ({panel.name}): {panel.title}. Error [m] (sosbox: box area, ✗ if it misses "
        f"the truth):\n\n{sweep_table(panel)}"
    )


def _snapshot(panel: SweepPanel, figures: dict[str, Path]) -> str:
    key = f"fig11{panel.name}"
    image = f"![Figure 11 ({panel.name})]({figures[key].name})\n\n" if key in figures else ""
    return (
        f"{image}Panel ({panel.name}), 20 % injected outliers, every beacon:\n\n"
        f"{snapshot_table(panel)}"
    )


def markdown(repro: Reproduction, figures: dict[str, Path]) -> str:
    """The text of ``report.md`` (figure paths relative to the report)."""
    f = _facts(repro)
    cfg = repro.config
    e = repro.elapsed
    values: dict[str, Any] = {
        "quick_flag": " --quick" if cfg.quick else "",
        "machine": _machine(),
        "total": f"{e['total']:.1f}",
        "t_tables": f"{e['tables']:.1f}",
        "t_sweep": f"{e['sweep']:.1f}",
        "fractions": ", ".join(f"{100 * x:g} %" for x in cfg.fractions),
        "time_budget": f"{cfg.time_budget:g}",
        "max_boxes": cfg.max_boxes,
        "quick_note": "\n- **Quick run**: a reduced set of fractions and sweep points."
        if cfg.quick
        else "",
        "clean_every": "every" if f["clean_all_truth"] else "**not every**",
        "clean_n": f["clean_n"],
        "sharp_within": f["sharp_within"],
        "sharp_n": f["sharp_n"],
        "sharp_over": " (the others: " + "; ".join(f["sharp_over"]) + ")"
        if f["sharp_over"]
        else "",
        "ambiguous": "; ".join(f["ambiguous"]) or "none",
        "noisy0_dead": f["noisy0_dead"],
        "noisy0_n": f["noisy0_n"],
        "ours_cpu": f"{f['ours_cpu']:.1f}",
        "paper_cpu": f"{f['paper_cpu']:.0f}",
        "speedup_min": f"{min(f['speedup']):.0f}",
        "speedup_max": f"{max(f['speedup']):.0f}",
        "miss": ", ".join(f["miss"]) if f["miss"] else "none",
        "sweep_summary": _sweep_summary(repro),
        "fig10": f"![Figure 10]({figures['fig10'].name})\n\n" if "fig10" in figures else "",
        "sweep_tables": "\n\n".join(_sweep_panel(p) for p in repro.sweep),
        "snapshots": "\n\n".join(_snapshot(p, figures) for p in repro.sweep),
    }
    for table in (1, 2, 3, 4):
        runs = repro.runs(table)
        values[f"table{table}"] = table_markdown(runs) if runs else ""
        values[f"figures{table}"] = _figures(runs, figures)
    return template("report").substitute(values)


def write_report(out: Path, repro: Reproduction) -> list[Path]:
    """Write figures, ``results.json`` and ``report.md`` into ``out``; return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    figures: dict[str, Path] = {}
    for r in repro.tables:
        if r.figure:
            figures[r.figure] = box_figure(out / f"{r.figure}.png", r)
    if repro.sweep:
        figures["fig10"] = sweep_figure(out / "fig10_outlier_sweep.png", repro.sweep)
        for p in repro.sweep:
            figures[f"fig11{p.name}"] = estimates_figure(out / f"fig11{p.name}_estimates.png", p)
    data = dumps(results_dict(repro), indent=1) + "\n"
    results = write_atomically(out / "results.json", data.encode("utf-8"))
    report = write_atomically(out / "report.md", markdown(repro, figures).encode("utf-8"))
    return [report, results, *figures.values()]
