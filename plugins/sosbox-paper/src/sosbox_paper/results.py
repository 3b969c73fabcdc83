"""``results.json``: every number of the report, JSON-ready."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from sosbox_range.output.document import beacon_to_dict

if TYPE_CHECKING:
    from sosbox_paper.runs import Reproduction
    from sosbox_range.mapping.results import BeaconOutcome

__all__ = ["results_dict"]


def _beacon_json(b: BeaconOutcome) -> dict[str, Any]:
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
