"""The markdown tables of the report: our Tables 1-4 beside the paper's, the sweep.

Cell marks: ``✗`` the box misses the truth, ``‡`` a guard stopped the
search, ``∅`` no box is consistent, ``*`` an ambiguous beacon.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from sosbox_paper.paper import NOISE_LABEL, STYLE

if TYPE_CHECKING:
    from sosbox_paper.runs import SweepPanel, TableRun
    from sosbox_range.mapping.results import BeaconResult

__all__ = ["corner_pair", "snapshot_table", "sweep_table", "table_markdown"]


def corner_pair(b: BeaconResult) -> bool:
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


def sweep_table(panel: SweepPanel) -> str:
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


def snapshot_table(panel: SweepPanel) -> str:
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
