"""``sosbox map``: a thin command-line layer over :mod:`sosbox_range.mapping.batch`.

Loaded at every ``sosbox`` start (to add the subcommand), so only argparse is
imported at module level; the work happens in :func:`run`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sosbox.plugin_api import CliCommand, LevelReport, Writer
    from sosbox_range.cli.map_config import RunConfig
    from sosbox_range.io.measurements import FloatArray, Measurements
    from sosbox_range.mapping.plan import MapPlan
    from sosbox_range.mapping.results import BeaconOutcome, MappingResult
    from sosbox_range.output.plan import OutputPlan

__all__ = ["PLOT_SUFFIXES", "check_outputs", "command", "configure", "describe_outcome", "run"]

HELP = "map range-only beacons: a guaranteed box per beacon from range measurements"

#: The suffixes ``--plot`` accepts, each naming its format (sosbox_range.output.plot.FORMATS).
PLOT_SUFFIXES = (".png", ".svg", ".pdf")

#: The examples ending ``sosbox map --help``.
EXAMPLES = """\
examples:
  D=plugins/sosbox-range/src/sosbox_range/data/plaza1   # the bundled data, in a checkout
  # every beacon, every setting chosen from the data, evaluated against the truth
  sosbox map $D/ranges.csv --trajectory $D/trajectory.csv --truth $D/beacons.csv \\
      -o out/plaza1.json --plot out/plaza1.png
  # one beacon, the band of a known sensor: ranges within +-1 m (times the unknown
  # scale s), one range in ten may be an outlier
  sosbox map $D/ranges.csv --beacon 5 --error-bound 1 --outliers 0.1
  # settings from a file (search settings at top level, map options under [map])
  sosbox map $D/ranges.csv --config settings.toml --jobs 2
  # every core, each beacon streamed to a JSON Lines file; after a crash the same
  # command keeps the beacons already written (--resume) and maps the rest
  sosbox map $D/ranges.csv --jobs 0 -o out/map.jsonl --resume

Exit status: 0 every beacon resolved; 1 some beacon empty, dead-ended, unfinished or
failed (results still written, a hint line says what to try); 2 bad input.
"""

#: Help of the shared search flags where ``sosbox map`` says more.
_SEARCH_HELP = {
    "outlier_fraction": "tolerated outlier share",
    "backend": "LMI backend (see `sosbox plugins`)",
    "fallback_split": "split for dead ends ('none': off)",
    "max_boxes": "guard: stop after N boxes",
    "time_budget": "guard: seconds per beacon",
}


#: The Settings fields of the shared search flags (``--outliers`` is map's own).
_FIELDS = (
    "backend",
    "split",
    "fallback_split",
    "outlier_fraction",
    "min_size",
    "verify",
    "max_boxes",
    "time_budget",
    "on_backend_error",
)


def _add_model_flags(g: argparse._ArgumentGroup) -> None:
    from sosbox.plugin_api import float_flag
    from sosbox_range.cli.map_defaults import number_or_auto
    from sosbox_range.models.registry import MODELS, model_help

    g.add_argument("--model", choices=tuple(MODELS), help=model_help())
    g.add_argument(
        "--scale-interval",
        type=float_flag,
        nargs=2,
        metavar=("LO", "HI"),
        help="--model scale: the interval searched for s (default: 0.8 1.2)",
    )
    g.add_argument(
        "--scale",
        type=float_flag,
        metavar="S",
        help="a known scale: ranges multiplied by S, the range model unless --model is "
        "given (guaranteed only if s = S; "
        "default: none, ranges as measured)",
    )
    g.add_argument(
        "--scale-resolution",
        type=number_or_auto,
        metavar="W|auto",
        help="--model scale: s is not split below this width; auto: E/10 over the largest "
        "range (default: auto; 0.002 with a given --error-bound)",
    )
    g.add_argument(
        "--calibration",
        metavar="CAL.json",
        help="--model scale: confine s to the interval of a `sosbox calibrate` file "
        "(default: none, --scale-interval)",
    )


def _add_output_flags(p: argparse.ArgumentParser) -> None:
    from sosbox_range.output.formats import DEFAULT, FORMATS, listed, names_with

    suffixes = "/".join(f.suffixes[0] for f in FORMATS.values())
    streams = names_with("streams")
    p.add_argument(
        "--format",
        choices=tuple(FORMATS),
        help=f"format of -o (default: the one its suffix {suffixes} names, "
        f"else {DEFAULT}); {listed(streams, 'or')} streams one beacon per line as beacons finish",
    )
    p.add_argument(
        "--crs",
        metavar="EPSG:CODE",
        help=f"--format {listed(names_with('crs'), 'or')}: declare the coordinates' reference "
        "system (e.g. EPSG:32633) (default: none declared)",
    )
    p.add_argument(
        "--leaves",
        action="store_true",
        help=f"{'/'.join(names_with('leaves'))}: write every leaf of each beacon's search "
        "(its box and kind) (default: off)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help=f"{'/'.join(streams)}: keep the beacons already in -o "
        f"FILE{FORMATS[streams[0]].suffixes[0]} (of a killed run), map the rest (default: off)",
    )


def configure(p: argparse.ArgumentParser) -> None:
    """Add the arguments of ``sosbox map``."""
    p.epilog = EXAMPLES
    _add_input_flags(p)
    _add_search_flags(p)
    _add_run_flags(p)


def _add_input_flags(p: argparse.ArgumentParser) -> None:
    """The input files and the outputs (``-o``, ``--plot``)."""
    p.add_argument(
        "measurements",
        metavar="MEASUREMENTS.csv",
        help="range measurements: a header with the columns beacon_id, robot_x, robot_y, "
        "[robot_z,] range (metres), then one row per range; other columns are ignored; "
        "or t, beacon_id, range with --trajectory",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="RESULT.json",
        help="write the result here; '-': standard output, the table then goes to stderr "
        "(default: none, the table only)",
    )
    _add_output_flags(p)
    p.add_argument(
        "--truth",
        metavar="BEACONS.csv",
        help="true beacon positions, columns beacon_id, x, y[, z] (metres), to evaluate each "
        "box (default: none)",
    )
    p.add_argument(
        "--trajectory",
        metavar="FILE.csv",
        help="robot path, columns t, x, y[, z] (seconds, metres): drawn in the figure; for a "
        "ranges file without robot positions (t, beacon_id, range) the positions are "
        "interpolated from it at each range's t (default: none)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="draw the map (overview and a zoom per beacon) into a figure: "
        f"{', '.join(PLOT_SUFFIXES)} by the suffix (default: none)",
    )
    p.add_argument(
        "--show-explored",
        action="store_true",
        help="--plot: also draw every box the searches evaluated (records them: slower) "
        "(default: off)",
    )


def _add_search_flags(p: argparse.ArgumentParser) -> None:
    """The ``search`` group: method, model, box, beacons, outliers, the shared search flags."""
    from sosbox.plugin_api import add_search_flags, float_flag
    from sosbox_range.cli.map_defaults import number_or_auto
    from sosbox_range.estimators.registry import estimator_list
    from sosbox_range.mapping.budget import AUTO_K

    g = p.add_argument_group("search")
    g.add_argument(
        "--method",
        metavar="NAME",
        help="sosbox (guaranteed boxes) or a point-estimate baseline: "
        f"{estimator_list()} (default: sosbox)",
    )
    g.add_argument(
        "--error-bound",
        type=number_or_auto,
        metavar="E|auto",
        help="ranges (times s) are within +-E metres of the true distance, 0: exact; auto: "
        "E = 2 sigma + |centre| of each beacon's residuals at its own robust fit, and then "
        "--min-size, --scale-resolution and --outliers auto unless given, --tighten and a "
        "point estimate (default: auto)",
    )
    g.add_argument(
        "--min-size",
        dest="min_size_spec",
        type=number_or_auto,
        metavar="S|auto",
        help="stop splitting at this size: m^2 in 2D, m^3 in 3D (--model scale: the position's "
        "area / volume); auto: a leaf of E/10 (default: auto; 0.01 with a given --error-bound)",
    )
    g.add_argument(
        "--tighten",
        action=argparse.BooleanOptionalAction,
        help="search each surviving hull again with a leaf 10 times finer, same budget "
        "(default: on; off with a given --error-bound)",
    )
    g.add_argument(
        "--box",
        type=float_flag,
        nargs="+",
        metavar="N",
        help="initial box in metres, XMIN YMIN XMAX YMAX (3D: XMIN YMIN ZMIN XMAX YMAX ZMAX) "
        "(default: derived from each beacon's ranges)",
    )
    g.add_argument(
        "--beacon",
        action="append",
        metavar="ID",
        help="map only this beacon (repeatable; default: every beacon of the file)",
    )
    _add_model_flags(g)
    g.add_argument(
        "--outliers",
        dest="outliers_spec",
        metavar="FRACTION|auto[:K]",
        help="tolerated outlier share, or auto[:K]: a budget tuned on each beacon's data, "
        "c_hi + ceil(K sqrt(c_hi + 1)), c_hi the fewest outliers a point is seen to have "
        f"(K default {AUTO_K:g}) (default: auto; 0.0 with a given --error-bound)",
    )
    shared = [f for f in _FIELDS if f not in ("outlier_fraction", "min_size")]
    add_search_flags(g, include=shared, help=_SEARCH_HELP)


def _add_run_flags(p: argparse.ArgumentParser) -> None:
    """The ``run`` group: config file, jobs, executor, fail-fast, verbosity."""
    from sosbox.plugin_api import add_verbosity_flags, int_flag
    from sosbox_range.parallel.executors import EXECUTORS, executor_help

    r = p.add_argument_group("run")
    r.add_argument(
        "--config",
        metavar="FILE.toml",
        help="settings file: search settings at top level, [backend_options.NAME] tables, "
        "map options under [map]; flags override it (default: none)",
    )
    r.add_argument(
        "--jobs",
        type=int_flag,
        metavar="N",
        help="beacons searched in parallel processes; 0: one per core (default: 1)",
    )
    r.add_argument("--executor", choices=tuple(EXECUTORS), help=executor_help())
    r.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="--executor dask: the address of a running Dask scheduler (tcp://host:8786) "
        "(default: none, a LocalCluster is started)",
    )
    r.add_argument(
        "--connect-timeout",
        type=float,
        metavar="SECONDS",
        help="--executor dask: seconds to reach the scheduler and hear it answer (default: 10)",
    )
    r.add_argument(
        "--fail-fast",
        action="store_true",
        help="stop at the first beacon whose search raises (default: record it as "
        "status error and map the others)",
    )
    add_verbosity_flags(r, "no progress bar and no table")


def describe_outcome(res: BeaconOutcome) -> str:
    """The ``-v`` line of a mapped beacon: status, box size, tests, time."""
    size = "" if res.size is None else f", box size {res.size:.4g}"
    tests = getattr(res, "stats", {}).get("tests")  # a baseline estimate runs no tests
    counted = "" if tests is None else f", {tests} tests"
    return f"beacon {res.id}: {res.status}{size}{counted}, {res.elapsed:.2f} s"


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse, before any work, outputs that cannot be written or would overwrite an input."""
    from sosbox.plugin_api import ConfigError, check_distinct, check_writable

    output = None if args.output == "-" else args.output  # "-": standard output
    check_distinct(
        {"-o": output, "--plot": args.plot},
        {
            "MEASUREMENTS.csv": args.measurements,
            "--truth": args.truth,
            "--trajectory": args.trajectory,
            "--config": args.config,
            "--calibration": args.calibration,
        },
    )
    for flag, target in (("-o", output), ("--plot", args.plot)):
        if target:
            check_writable(target, flag)
    if args.plot and Path(args.plot).suffix.lower() not in PLOT_SUFFIXES:
        raise ConfigError(
            f"--plot: {args.plot} must end in {', '.join(PLOT_SUFFIXES[:-1])} or "
            f"{PLOT_SUFFIXES[-1]} (the suffix chooses the figure format)"
        )
    if getattr(args, "show_explored", False) and not args.plot:
        raise ConfigError("--show-explored draws into the figure: give --plot FILE too")


#: The names of the map options in messages: their flags.
_LABELS = {
    "backend": "--backend",
    "split": "--split",
    "fallback_split": "--fallback-split",
    "box": "--box",
}


def run(args: argparse.Namespace) -> int:
    """Execute ``sosbox map``; returns the exit status (errors raise SosboxError)."""
    from sosbox_range.cli.map_config import resolve_args
    from sosbox_range.cli.map_report import report, warn_outside_span, warn_units
    from sosbox_range.io.measurements import load_measurements, load_trajectory, load_truth
    from sosbox_range.mapping.plan import plan_mapping
    from sosbox_range.output.plan import OutputPlan

    check_outputs(args)
    outputs = OutputPlan.from_args(args)
    data = load_measurements(args.measurements, trajectory=args.trajectory)
    truth = load_truth(args.truth, data.dim) if args.truth else None
    trajectory = load_trajectory(args.trajectory) if args.trajectory else None
    warn_outside_span(data, args.trajectory)
    cfg = resolve_args(args, data.dim)
    plan = plan_mapping(data, cfg.options, truth, cfg.beacons, _LABELS)
    warn_units([b for b in data.beacons if cfg.beacons is None or b.id in cfg.beacons], cfg.options)
    todo = outputs.remaining(plan.data, cfg.options, truth)  # all unless --resume found some
    try:
        mapped = plan.only(todo) if outputs.resumed.beacons else plan
        result = _map(args, cfg, mapped, outputs) if todo else None
    finally:
        outputs.close()
    inputs = {
        "truth": args.truth,
        "trajectory": args.trajectory,
        "beacons": None if cfg.beacons is None else list(cfg.beacons),
        "jobs": cfg.jobs,
    }
    _write(args, outputs, result, inputs, plan.data, trajectory)
    return report(args, outputs, result)


def _map(
    args: argparse.Namespace, cfg: RunConfig, plan: MapPlan, outputs: OutputPlan
) -> MappingResult:
    """Run ``plan`` on the executor of ``cfg``, with a progress display."""
    import logging

    from sosbox.plugin_api import ProgressDisplay, console, verbosity
    from sosbox_range.mapping.batch import run_plan
    from sosbox_range.parallel.executors import start_executor

    pool, close_pool, workers = start_executor(
        cfg.executor,
        workers=cfg.jobs if cfg.jobs_given else None,
        scheduler=cfg.scheduler,
        connect_timeout=cfg.connect_timeout,
    )
    level = verbosity(args)
    log = logging.getLogger("sosbox.range")
    try:
        with (
            console(level) as handler,
            ProgressDisplay(
                log,
                level,
                total=len(plan.data.beacons),
                desc="mapping",
                unit="beacon",
                handler=handler,
            ) as shown,
        ):

            def advance(res: BeaconOutcome) -> None:
                outputs.on_result(res)
                shown.advance(describe_outcome(res), postfix=f"beacon {res.id} done")
                log.debug("beacon %s: counters %s", res.id, getattr(res, "stats", {}))

            def on_level(beacon_id: str, report: LevelReport) -> None:
                shown.level(report, f"beacon {beacon_id}")

            return run_plan(
                plan,
                jobs=workers or cfg.jobs,  # a Dask cluster's workers, else --jobs
                executor=pool,
                fail_fast=cfg.fail_fast,
                on_result=advance,
                # the zooms draw the best clusters' leaves; --leaves writes the leaves
                keep_search=bool(args.plot) or outputs.leaves,
                on_level=on_level,
            )
    finally:
        close_pool()


def _write(
    args: argparse.Namespace,
    outputs: OutputPlan,
    result: MappingResult | None,
    inputs: dict[str, Any],
    selected: Measurements,
    trajectory: FloatArray | None,
) -> None:
    """Write ``-o`` and ``--plot`` together (neither if one fails), then standard output."""
    from sosbox.plugin_api import ConfigError
    from sosbox_range.output import document as output

    files: list[tuple[str, Writer]] = outputs.files(result, inputs, selected.ids)
    if args.plot and result is not None:
        from sosbox_range.output.plot import save_figure

        positions = selected.robot_positions
        fmt = Path(args.plot).suffix.lower()[1:]
        drawn = result

        def draw(fh: IO[bytes]) -> None:
            save_figure(fh, drawn, positions, trajectory, fmt=fmt, show_explored=args.show_explored)

        files.append((args.plot, draw))
    try:
        output.write_together(files)
    except ConfigError as exc:
        raise outputs.explain(exc) from None
    outputs.emit(result, inputs)


def command() -> CliCommand:
    """The record registered through the ``sosbox_cli_commands`` hook."""
    from sosbox.plugin_api import CliCommand

    return CliCommand("map", HELP, configure, run)
