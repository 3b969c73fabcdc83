"""``sosbox locate``: a certified box per epoch for a robot ranging to known beacons."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sosbox.plugin_api import CliCommand
    from sosbox_range.localization.motion import MotionBound

__all__ = ["command"]

HELP = "locate a robot against known beacons from its ranges and a motion bound"

EXAMPLES = """\
examples:
  D=plugins/sosbox-range/src/sosbox_range/data/plaza1   # the bundled data, in a checkout
  # surveyed beacons, odometry distances as the motion bound, the known range scale
  sosbox locate $D/ranges.csv --beacons $D/beacons.csv --odometry $D/odometry.csv \\
      --scale 0.934 --error-bound 1 -o out/locate.json --truth $D/trajectory.csv
  # the beacons as boxes of a sosbox map result, a speed bound
  sosbox locate $D/ranges.csv --beacons out/plaza1.json --speed 2 --scale 0.934 \\
      --error-bound 1 -o out/locate-mapped.json
  # each epoch's search streamed to a JSON Lines file, a figure; after a crash the same
  # command keeps the epochs already searched (--resume) and searches the rest
  sosbox locate $D/ranges.csv --beacons $D/beacons.csv --odometry $D/odometry.csv \\
      --scale 0.934 -o out/locate.jsonl --resume --plot out/locate.png

Exit status: 0 every epoch has a box; 1 some epoch has none (results still written);
2 bad input.
"""

#: Defaults of the options (stated in the help).
WINDOW = 3.0
MIN_SIZE = 0.1


def configure(p: argparse.ArgumentParser) -> None:
    from sosbox.plugin_api import float_flag
    from sosbox_range.cli.map_defaults import AUTO, number_or_auto
    from sosbox_range.localization.motion import ODOMETRY_FLOOR, ODOMETRY_PER_METRE

    p.epilog = EXAMPLES
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument(
        "ranges",
        metavar="RANGES",
        help="range log: CSV t,beacon_id,range, libRSF "
        "text (range2 lines) or GTSAM's Plaza *_TD.txt",
    )
    p.add_argument(
        "--input-format",
        choices=("csv", "librsf", "gtsam"),
        help="the format of RANGES and --odometry (default: detected from the content)",
    )
    p.add_argument(
        "--beacons",
        metavar="B",
        help="surveyed beacons (CSV beacon_id,x,y) or a "
        "`sosbox map` JSON result, whose boxes are used (default: the module "
        "positions of a libRSF log)",
    )
    motion = p.add_mutually_exclusive_group(required=True)
    motion.add_argument(
        "--odometry",
        metavar="O",
        help="odometry (CSV t,distance,delta_heading; "
        "libRSF odom2; GTSAM *_DR.txt): its distances bound the motion, no heading used "
        "(default: none; --odometry or --speed is needed)",
    )
    motion.add_argument(
        "--speed",
        type=float_flag,
        metavar="V",
        help="the robot is never faster than V m/s (default: none)",
    )
    p.add_argument(
        "--odometry-error",
        type=float_flag,
        nargs=2,
        metavar=("A", "B"),
        help="the odometry distance L may be short by A x L + B metres "
        f"(default: {ODOMETRY_PER_METRE:g} {ODOMETRY_FLOOR:g})",
    )
    p.add_argument(
        "--error-bound",
        type=number_or_auto,
        default=AUTO,
        metavar="E|auto",
        help="every range (times s) is within +-E metres of the true distance, outliers "
        "aside; auto: 2 sigma + |centre| of the residuals along a first path located with "
        "every 10th epoch (default: auto)",
    )
    scale = p.add_mutually_exclusive_group()
    scale.add_argument(
        "--scale", type=float_flag, metavar="S", help="a known range scale (default: none, s = 1)"
    )
    scale.add_argument(
        "--scale-interval",
        type=float_flag,
        nargs=2,
        metavar=("LO", "HI"),
        help="s is unknown in [LO, HI] (folded into the band; default: none)",
    )
    scale.add_argument(
        "--calibration",
        metavar="CAL.json",
        help="s in the interval of a `sosbox calibrate` file (default: none)",
    )
    p.add_argument(
        "--outliers",
        default="auto",
        metavar="FRACTION|auto[:K]",
        help="outliers tolerated per epoch (default: auto, K = 1)",
    )
    p.add_argument(
        "--window",
        type=float_flag,
        default=WINDOW,
        metavar="W",
        help=f"an epoch uses the ranges within +-W s (default: {WINDOW:g})",
    )
    p.add_argument(
        "--every",
        type=float_flag,
        metavar="DT",
        help="an epoch every DT s (default: at every range time)",
    )
    p.add_argument(
        "--min-size",
        type=float_flag,
        default=MIN_SIZE,
        metavar="S",
        help=f"leaf area in m^2 (default: {MIN_SIZE:g})",
    )
    p.add_argument(
        "--no-smooth", action="store_true", help="no tube contraction (default: contract)"
    )
    _add_output_flags(p)
    p.add_argument(
        "--truth",
        metavar="TRAJ",
        help="true path (CSV t,x,y[,heading] or libRSF "
        "point2 lines), to evaluate only (default: none)",
    )
    p.add_argument("--quiet", action="store_true", help="no summary (default: off)")


def _add_output_flags(p: argparse.ArgumentParser) -> None:
    from sosbox_range.output.formats import listed, names_with
    from sosbox_range.output.locate_formats import LOCATE_FORMATS
    from sosbox_range.output.locate_plot import PLOT_SUFFIXES

    suffixes = "/".join(f.suffixes[0] for f in LOCATE_FORMATS.values())
    streams = names_with("streams", LOCATE_FORMATS)
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUT",
        help=f"the result, in the format its suffix ({suffixes}) or --format names; '-': "
        "standard output, the summary then goes to stderr",
    )
    p.add_argument(
        "--format",
        choices=tuple(LOCATE_FORMATS),
        help=f"format of -o (default: by its suffix); {listed(streams, 'or')} streams each "
        "epoch's own search as it ends",
    )
    p.add_argument(
        "--crs",
        metavar="EPSG:CODE",
        help=f"--format {listed(names_with('crs', LOCATE_FORMATS), 'or')}: declare the "
        "coordinates' reference system (default: none declared)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help=f"{'/'.join(streams)}: keep the epochs already searched in -o "
        f"FILE{LOCATE_FORMATS[streams[0]].suffixes[0]} (of a killed run or a finished one), "
        "search the rest (default: off)",
    )
    p.add_argument(
        "--plot",
        metavar="FIG",
        help="draw the boxes, the estimate path, the truth and the beacons, with a zoom "
        f"strip: {', '.join(PLOT_SUFFIXES)} by the suffix (default: none)",
    )


def _motion(args: argparse.Namespace) -> MotionBound:
    from sosbox.plugin_api import ConfigError
    from sosbox_range.io.odometry import read_odometry
    from sosbox_range.localization.motion import OdometryBound, SpeedBound

    if args.speed is not None:
        if args.odometry_error is not None:
            raise ConfigError("--odometry-error needs --odometry (not --speed)")
        return SpeedBound(args.speed)
    odometry = read_odometry(args.odometry, args.input_format)
    if args.odometry_error is None:
        return OdometryBound(odometry)
    return OdometryBound(odometry, *args.odometry_error)


def _scale(args: argparse.Namespace) -> tuple[float, float] | None:
    from sosbox.plugin_api import ConfigError
    from sosbox_range.mapping.calibration_file import load_calibration

    if args.scale is not None:
        if not args.scale > 0:
            raise ConfigError(f"--scale must be > 0, got {args.scale:g}")
        return (args.scale, args.scale)
    if args.scale_interval is not None:
        lo, hi = args.scale_interval
        if not 0 < lo <= hi:
            raise ConfigError(f"--scale-interval needs 0 < LO <= HI, got {lo:g} {hi:g}")
        return (lo, hi)
    if args.calibration is not None:
        return load_calibration(args.calibration, 2)
    return None


def run(args: argparse.Namespace) -> int:
    """Execute ``sosbox locate``; returns the exit status (errors raise SosboxError)."""
    from dataclasses import replace

    import numpy as np

    from sosbox.plugin_api import ConfigError, Settings
    from sosbox_range.cli.map_config import parse_outliers
    from sosbox_range.cli.map_defaults import is_auto
    from sosbox_range.io.range_log import read_range_log
    from sosbox_range.io.true_path import read_true_path
    from sosbox_range.localization.anchors import (
        anchors_from_file,
        anchors_from_points,
        mapped_boxes,
    )
    from sosbox_range.localization.band import choose_band
    from sosbox_range.localization.epochs import epochs_of
    from sosbox_range.localization.evaluation import evaluate
    from sosbox_range.localization.locate import LocateOptions, locate
    from sosbox_range.models.range_models import BoundedError
    from sosbox_range.output.locate_document import beacon_entries, locate_document
    from sosbox_range.output.locate_fingerprint import LocateFingerprint, run_settings
    from sosbox_range.output.locate_plan import LocatePlan

    for flag, value in (("--window", args.window), ("--every", args.every)):
        if value is not None and not (np.isfinite(value) and value >= 0):
            raise ConfigError(f"{flag} must be a finite number >= 0, got {value:g}")
    if args.every is not None and args.every == 0:
        raise ConfigError("--every must be > 0, got 0")
    read = {"RANGES": args.ranges, "--beacons": args.beacons, "--odometry": args.odometry}
    plan = LocatePlan.from_args(
        args, {**read, "--truth": args.truth, "--calibration": args.calibration}
    )
    log = read_range_log(args.ranges, args.input_format)
    left_out: list[str] = []
    if args.beacons is not None:
        anchors, left_out = anchors_from_file(args.beacons)
    elif log.beacon_positions:
        anchors = anchors_from_points(log.beacon_positions)
    else:
        raise ConfigError("sosbox locate needs --beacons (the log gives no beacon positions)")
    if any(len(a.centre) != 2 for a in anchors.values()):
        raise ConfigError("--beacons: sosbox locate is 2D (beacon_id,x,y)")
    motion = _motion(args)
    truth = read_true_path(args.truth) if args.truth else None
    chosen = is_auto(args.error_bound)
    if not chosen and not args.error_bound > 0:
        raise ConfigError(f"--error-bound must be > 0 or auto, got {args.error_bound:g}")
    fraction, k = parse_outliers(args.outliers)
    settings = Settings(min_size=args.min_size, outlier_fraction=fraction or 0.0)
    scale = _scale(args)
    options = LocateOptions(
        BoundedError(1.0 if chosen else args.error_bound),
        settings,
        args.window,
        args.every,
        k,
        not args.no_smooth,
        scale,
    )
    plan.start(
        LocateFingerprint.of(
            run_settings(options, chosen), (log.t, log.beacon_ids, log.ranges), anchors, motion
        )
    )
    band: dict[str, Any] | None = None
    if chosen:
        value, band = plan.resumed_band() or (None, None)
        if value is None or band is None:  # not chosen yet (no file resumed)
            picked = choose_band(log.t, log.beacon_ids, log.ranges, anchors, motion, options)
            value, band = picked.value, {"error_bound": picked.to_dict()}
        options = replace(options, model=BoundedError(value))
    plan.begin({"error_bound": options.model.error_bound, **({"chosen": band} if band else {})})
    try:
        result = locate(
            log.t,
            log.beacon_ids,
            log.ranges,
            anchors,
            motion,
            options,
            known=plan.known,
            on_search=plan.on_search,
        )
    finally:
        plan.close()
    if band is not None:
        result = replace(result, assumptions={**result.assumptions, "chosen": band})
    inputs: dict[str, Any] = {
        "ranges": args.ranges,
        "beacons": args.beacons,
        "beacons_left_out": left_out,
        "truth": args.truth,
    }
    scores = summary = None
    if truth is not None:
        at = np.array([e.t for e in result.epochs])
        epochs = epochs_of(
            log.t, log.beacon_ids, log.ranges, anchors, motion, args.window, at, scale
        )
        scores, summary = evaluate(epochs, result.epochs, truth.at(at), options.model)
    beacons = beacon_entries(anchors, mapped_boxes(args.beacons) if args.beacons else None)
    plan.write(locate_document(result, 2, inputs, scores, summary, beacons))
    if not args.quiet:
        with plan.summary_stream():
            _summary(result, summary)
    return 0 if all(e.lo is not None for e in result.epochs) else 1


def _summary(result: Any, evaluation: dict[str, Any] | None) -> None:
    from collections import Counter

    import numpy as np

    areas = [e.area for e in result.epochs if e.area is not None]
    statuses = ", ".join(
        f"{n} {s}" for s, n in sorted(Counter(e.status for e in result.epochs).items())
    )
    print(f"{len(result.epochs)} epochs: {statuses}")
    if areas:
        print(f"box area: median {np.median(areas):.3g} m^2, max {max(areas):.3g} m^2")
    t = result.timing
    print(f"CPU {t['total']:.1f} s ({1000 * t['per_epoch']:.1f} ms per epoch)")
    if evaluation is not None:
        share = evaluation["contained_fraction"]
        print(
            f"against the truth: {evaluation['contained']} of {evaluation['epochs']} epochs inside "
            f"({100 * share:.2f} %), estimate ATE {evaluation['ate']:.3f} m"
            if share is not None
            else "against the truth: no epoch inside the true path's span"
        )
    chosen = result.assumptions.get("chosen", {}).get("error_bound")
    if chosen is not None:
        print(f"error bound chosen from the data: {chosen['how']}")
    print(
        f"guarantee, conditional on E = {result.assumptions['error_bound']:g} and each epoch's "
        f"budget: {result.assumptions['motion']}",
        file=sys.stdout,
    )


def command() -> CliCommand:
    """The record registered through the ``sosbox_cli_commands`` hook."""
    from sosbox.plugin_api import CliCommand

    return CliCommand("locate", HELP, configure, run)
