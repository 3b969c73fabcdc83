"""``sosbox calibrate``: certify the range scale from beacons whose positions are surveyed.

A thin layer over :func:`sosbox_range.mapping.calibration.calibrate`; loaded at every
``sosbox`` start, so only argparse is imported at module level.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sosbox.plugin_api import CliCommand
    from sosbox_range.mapping.calibration import Calibration

__all__ = ["command", "configure", "run"]

HELP = "certify the range scale s from ranges to beacons whose positions are surveyed"

#: The examples ending ``sosbox calibrate --help``.
EXAMPLES = """\
examples:
  D=plugins/sosbox-range/src/sosbox_range/data/plaza1   # the bundled data, in a checkout
  # certify s from two surveyed beacons, ranges within +-1 m, 8 % outliers tolerated
  sosbox calibrate $D/ranges.csv --beacons $D/beacons.csv --error-bound 1 \\
      --outliers 0.08 --beacon 5 --beacon 6 -o cal.json
  # then map the other beacons with s confined to the certified interval
  sosbox map $D/ranges.csv --beacon 0 --model scale --error-bound 1 --outliers auto \\
      --calibration cal.json

Exit status: 0 an interval for s was certified; 2 bad input.
"""

#: The shared search flags that make sense for the 1-D search on s.
_FLAGS = ("backend", "outlier_fraction", "verify", "max_boxes", "time_budget", "on_backend_error")
_SEARCH_HELP = {
    "outlier_fraction": "tolerated outlier share per beacon",
    "time_budget": "guard: seconds per beacon",
}


def configure(p: argparse.ArgumentParser) -> None:
    """Add the arguments of ``sosbox calibrate``."""
    from sosbox.plugin_api import add_search_flags, float_flag
    from sosbox_range.mapping.calibration import DEFAULT_RESOLUTION

    p.epilog = EXAMPLES
    p.add_argument(
        "measurements",
        metavar="RANGES.csv",
        help="range measurements, as for sosbox map: columns beacon_id, robot_x, robot_y, "
        "[robot_z,] range (metres)",
    )
    p.add_argument(
        "--beacons",
        required=True,
        metavar="SURVEYED.csv",
        help="surveyed beacon positions, columns beacon_id, x, y[, z] in metres, as --truth of "
        "sosbox map (required)",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="CAL.json",
        help="write the calibration here, for sosbox map --calibration (default: none)",
    )
    g = p.add_argument_group("calibration")
    g.add_argument(
        "--error-bound",
        type=float_flag,
        required=True,
        metavar="E",
        help="scaled ranges are within +-E metres of the true distance: |s r - d| <= E (required)",
    )
    g.add_argument(
        "--scale-interval",
        type=float_flag,
        nargs=2,
        metavar=("LO", "HI"),
        default=(0.8, 1.2),
        help="search s in [LO, HI] (default: 0.8 1.2)",
    )
    g.add_argument(
        "--resolution",
        type=float_flag,
        metavar="W",
        default=DEFAULT_RESOLUTION,
        help=f"split s down to intervals of width W (default: {DEFAULT_RESOLUTION:g})",
    )
    g.add_argument(
        "--beacon",
        action="append",
        metavar="ID",
        help="calibrate on this surveyed beacon (repeatable; default: every surveyed beacon)",
    )
    add_search_flags(g, include=_FLAGS, help=_SEARCH_HELP)
    p.add_argument("--quiet", action="store_true", help="no table (default: off)")


def _check_options(args: argparse.Namespace) -> None:
    """Refuse bad values naming their flag, before any file is read."""
    from sosbox.plugin_api import ConfigError, positive
    from sosbox_range.models.range_models import ScaledRange

    try:
        ScaledRange(args.error_bound)
    except ConfigError as exc:
        raise ConfigError(f"--error-bound: {exc}") from None
    try:
        ScaledRange(args.error_bound, tuple(args.scale_interval))
    except ConfigError as exc:
        raise ConfigError(f"--scale-interval: {exc}") from None
    wanted = "a finite number > 0"
    positive(args.resolution, "--resolution:", wanted=wanted, bound=wanted, is_normal=True)


def format_table(cal: Calibration) -> str:
    """The per-beacon intervals and their intersection, as text."""
    lines = [f"{'beacon':>8}  {'lo':>10}  {'hi':>10}  {'width':>9}  {'N':>5}  {'outl':>4}  pieces"]
    for b in cal.per_beacon:
        assert b.lo is not None and b.hi is not None
        lines.append(
            f"{b.id:>8}  {b.lo:10.6f}  {b.hi:10.6f}  {b.hi - b.lo:9.6f}  "
            f"{b.n_measurements:5d}  {b.outliers_tolerated:4d}  {b.pieces}"
        )
    lo_by, hi_by = cal.bounded_by
    lines.append(
        f"scale in [{cal.lo:.6f}, {cal.hi:.6f}] (width {cal.width:.6f}; "
        f"lo from beacon {lo_by}, hi from beacon {hi_by})"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Execute ``sosbox calibrate``; returns the exit status (errors raise SosboxError)."""
    from sosbox.plugin_api import (
        Settings,
        apply_overrides,
        check_distinct,
        check_writable,
        json_bytes,
        settings_overrides,
        write_atomically,
    )
    from sosbox_range.io.measurements import load_measurements, load_truth
    from sosbox_range.mapping.calibration import calibrate

    check_distinct(
        {"-o": args.output}, {"RANGES.csv": args.measurements, "--beacons": args.beacons}
    )
    if args.output:
        check_writable(args.output, "-o")
    _check_options(args)
    settings = apply_overrides(Settings(), settings_overrides(args))
    data = load_measurements(args.measurements)
    surveyed = load_truth(args.beacons, data.dim)
    cal = calibrate(
        data,
        surveyed,
        error_bound=args.error_bound,
        outlier_fraction=settings.outlier_fraction,
        scale_interval=tuple(args.scale_interval),
        beacons=args.beacon,
        resolution=args.resolution,
        settings=settings,
    )
    for b in cal.per_beacon:
        if not b.complete:
            print(
                f"sosbox: warning: beacon {b.id!r}: a guard stopped the search; "
                "its interval holds unfinished leaves",
                file=sys.stderr,
            )
    if args.output:
        inputs = {"measurements": args.measurements, "surveyed": args.beacons}
        write_atomically(args.output, json_bytes(cal.to_dict(inputs), "-o"))
    if not args.quiet:
        print(format_table(cal))
    return 0


def command() -> CliCommand:
    """The record registered through the ``sosbox_cli_commands`` hook."""
    from sosbox.plugin_api import CliCommand

    return CliCommand("calibrate", HELP, configure, run)
