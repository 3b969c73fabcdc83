"""What ``sosbox map`` says after a run: warnings, the table, the hint line of exit status 1."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Sequence

    from sosbox_range.io.measurements import BeaconData, Measurements
    from sosbox_range.mapping.options import MapOptions
    from sosbox_range.mapping.results import MappingResult
    from sosbox_range.output.plan import OutputPlan

__all__ = ["report", "statuses_hint", "unresolved_hint", "warn_outside_span", "warn_units"]


def warn_outside_span(data: Measurements, trajectory: str | None) -> None:
    """One warning line for the ranges refused outside the trajectory's time span."""
    from sosbox_range.io.measurements import seconds

    if data.outside_span and data.span is not None:
        total = data.n_measurements + data.outside_span
        print(
            f"sosbox: warning: {data.outside_span} of {total} ranges lie outside the time span "
            f"of {trajectory} (t = {seconds(data.span[0])} to {seconds(data.span[1])} s) "
            "and are not used",
            file=sys.stderr,
        )


def warn_units(beacons: Sequence[BeaconData], options: MapOptions) -> None:
    """One warning per units rule the data break (:func:`~sosbox_range.mapping.units.check_units`).

    The band is checked when given (a band chosen per beacon comes from the
    ranges themselves); ``s`` ranges over the scale model's interval, else is
    the known ``--scale`` (1 without one).
    """
    from sosbox_range.mapping.units import check_units

    model = options.model
    band = None if "error_bound" in options.choose else model.error_bound
    known = options.range_scale or 1.0
    interval = getattr(model, "scale_interval", None) or (known, known)
    for line in check_units(beacons, band, options.box, interval).warnings:
        print(f"sosbox: warning: {line}", file=sys.stderr)


def _warn_failed(result: MappingResult) -> None:
    for b in result.beacons:
        if b.status == "failed":
            print(f"sosbox: warning: beacon {b.id!r} failed: {b.message}", file=sys.stderr)
        elif b.status == "error":
            print(f"sosbox: warning: beacon {b.id!r}: error: {b.message}", file=sys.stderr)


#: Statuses of a beacon without a resolved box, each with what to try.
_UNRESOLVED = {
    "empty": "raise --error-bound, tolerate more outliers (--outliers 0.2, or --outliers auto), "
    "or try --model scale if the ranges read long or short",
    "dead_end": "raise --error-bound or --outliers, or allow a larger --min-size",
    "unfinished": "raise --max-boxes or --time-budget, or allow a larger --min-size",
    "failed": "use fewer --jobs or a larger --min-size (a worker died, e.g. out of memory)",
    "error": "see the beacon's message (its search raised; --fail-fast stops at the first)",
}


def unresolved_hint(result: MappingResult) -> str | None:
    """One line for the beacons left without a resolved box, and what to try; None if none.

    Exit status 1 goes with it: the results are written, but some beacon has
    no answer (``empty``, ``dead_end``, ``unfinished``, ``failed`` or ``error``).
    """
    return statuses_hint([(b.id, b.status) for b in result.beacons])


def statuses_hint(statuses: list[tuple[str, str]]) -> str | None:
    """:func:`unresolved_hint` from ``(id, status)`` pairs (resumed beacons included)."""
    parts = []
    for status, advice in _UNRESOLVED.items():
        ids = [i for i, s in statuses if s == status]
        if ids:
            parts.append(f"{status}: beacon{'s' * (len(ids) > 1)} {', '.join(ids)}: {advice}")
    if not parts:
        return None
    n = sum(s in _UNRESOLVED for _, s in statuses)
    return f"{n} of {len(statuses)} beacons have no resolved box; " + "; ".join(parts)


def report(args: argparse.Namespace, outputs: OutputPlan, result: MappingResult | None) -> int:
    """Show the table and the hint line; the exit status (1: some beacon unresolved)."""
    from sosbox_range.output import document as output

    lines = []
    if result is not None:
        _warn_failed(result)
        lines.append(output.format_table(result))
    if outputs.resumed.beacons:
        lines.append(f"{len(outputs.resumed.beacons)} beacons resumed from {args.output}")
    if not args.quiet:
        outputs.show(lines)
    hint = statuses_hint(outputs.statuses(result))
    if hint is not None:
        print(f"sosbox: hint: {hint}", file=sys.stderr)
        return 1
    return 0
