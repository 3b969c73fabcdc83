"""What the data chose and the guarantee given it: JSON ``settings.chosen``, the table footer.

A box of ``sosbox map`` is guaranteed conditionally on its assumptions: the
band ``E`` (every inlier range within ``E`` of the scaled distance), the
budget (at most ``tolerated`` outliers) and the scale interval searched.
When the data chose some of them, the output says which, with the value per
beacon and how it was chosen, and states the guarantee with them.
"""

from __future__ import annotations

from typing import Any

from sosbox_range.mapping.results import BeaconResult, MappingResult

__all__ = ["chosen_footer", "chosen_summary", "guarantee"]

#: How each choice is made, in words (the per-beacon ``how`` gives the figures).
RULES = {
    "error_bound": "2 sigma + |centre| of the residuals at the beacon's robust fit",
    "min_size": "a leaf of E/10",
    "scale_resolution": "E/10 over the largest range",
    "outliers": "c_hi + ceil(K sqrt(c_hi + 1)), c_hi the fewest outliers seen at a point",
}

_VALUE = {
    "error_bound": lambda chosen: chosen.get("error_bound", {}).get("value"),
    "min_size": lambda chosen: chosen.get("resolution", {}).get("min_size"),
    "scale_resolution": lambda chosen: chosen.get("resolution", {}).get("scale_resolution"),
}


def _searched(result: MappingResult) -> list[BeaconResult]:
    return [b for b in result.beacons if isinstance(b, BeaconResult)]


def chosen_summary(result: MappingResult) -> dict[str, Any] | None:
    """``settings.chosen``: per chosen setting, its rule and each beacon's value (None: none)."""
    options = result.options
    out: dict[str, Any] = {}
    beacons = _searched(result)
    for name in sorted(options.choose, key=list(RULES).index):
        values = {b.id: _VALUE[name](b.chosen or {}) for b in beacons}
        out[name] = {"how": RULES[name], "per_beacon": values}
    if options.auto_outliers is not None:
        tolerated = {b.id: (b.budget or {}).get("tolerated") for b in beacons}
        out["outliers"] = {
            "how": RULES["outliers"],
            "K": options.auto_outliers,
            "per_beacon": tolerated,
        }
    return out or None


def guarantee(b: BeaconResult, result: MappingResult) -> str:
    """One beacon's guarantee in words, with the assumptions it is conditional on."""
    e = (b.chosen or {}).get("error_bound", {}).get("value", result.options.error_bound)
    scale = result.options.model.extra_unknowns
    interval = f", s in [{scale[0].interval[0]:g}, {scale[0].interval[1]:g}]" if scale else ""
    where = "the box" if len(b.clusters) == 1 else f"one of the {len(b.clusters)} clusters"
    return (
        f"{b.id}: every position with at most {b.outliers_tolerated} of {b.n_measurements} "
        f"ranges outside +-{e:g} m{interval} is in {where}"
    )


def chosen_footer(result: MappingResult) -> list[str]:
    """The table's footer: what the data chose and the conditional guarantee (empty: nothing)."""
    summary = chosen_summary(result)
    if summary is None:
        return []
    lines = ["chosen from each beacon's data (how: JSON settings.chosen, beacons[].chosen):"]
    for name, record in summary.items():
        values = [v for v in record["per_beacon"].values() if v is not None]
        span = (
            "-"
            if not values
            else f"{min(values):.3g}"
            + (f" to {max(values):.3g}" if max(values) != min(values) else "")
        )
        label = "outliers tolerated" if name == "outliers" else name
        lines.append(f"  {label}: {span} ({record['how']})")
    lines.append("guarantee, conditional on those choices:")
    lines += [f"  {guarantee(b, result)}" for b in _searched(result) if b.box is not None]
    return lines
