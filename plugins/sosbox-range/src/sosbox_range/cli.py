"""``sosbox map``: a thin command-line layer over :mod:`sosbox_range.mapping`.

Loaded at every ``sosbox`` start (to add the subcommand), so only argparse is
imported at module level; the work happens in :func:`run`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sosbox.plugin_api import CliCommand, Writer
    from sosbox_range.mapping import BeaconOutcome, MappingResult

__all__ = ["check_outputs", "command", "configure", "run"]

HELP = "map range-only beacons: a guaranteed box per beacon from range measurements"

#: Help of the shared search flags where ``sosbox map`` says more.
_SEARCH_HELP = {
    "outlier_fraction": "tolerated outlier share",
    "min_size": "stop splitting at this size (--model scale: position area / volume)",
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
    g.add_argument(
        "--model",
        choices=("range", "scale"),
        help="range (default: exact, or bounded with --error-bound) or scale: "
        "an unknown range scale s searched with the position, |s r - d| <= E",
    )
    g.add_argument(
        "--scale-interval",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        help="--model scale: the interval searched for s (default: 0.8 1.2)",
    )
    g.add_argument(
        "--scale",
        type=float,
        metavar="S",
        help="a known scale: ranges multiplied by S, range model (guaranteed only if s = S)",
    )
    g.add_argument(
        "--scale-resolution",
        type=float,
        metavar="W",
        help="--model scale: s is not split below this width (default: 0.002)",
    )
    g.add_argument(
        "--calibration",
        metavar="CAL.json",
        help="--model scale: confine s to the interval of a calibration file",
    )


def configure(p: argparse.ArgumentParser) -> None:
    """Add the arguments of ``sosbox map``."""
    from sosbox.plugin_api import add_search_flags

    p.add_argument("measurements", metavar="MEASUREMENTS.csv", help="range measurement CSV")
    p.add_argument("-o", "--output", metavar="RESULT.json", help="write the JSON result here")
    p.add_argument("--truth", metavar="BEACONS.csv", help="true beacon positions, to evaluate")
    p.add_argument(
        "--trajectory", metavar="FILE.csv", help="robot path (t,x,y[,z]) drawn in the figure"
    )
    p.add_argument("--plot", metavar="FILE.png", help="draw the result into a PNG figure")
    g = p.add_argument_group("search")
    g.add_argument(
        "--method",
        metavar="NAME",
        help="sosbox (default: guaranteed boxes) or a point-estimate baseline: "
        "trilat, lm, occgrid, robust-lm (robust fit started from the sosbox box)",
    )
    g.add_argument(
        "--error-bound",
        type=float,
        metavar="E",
        help="ranges are within +-E of the true distance (default 0: exact model)",
    )
    g.add_argument(
        "--box",
        type=float,
        nargs="+",
        metavar="N",
        help="initial box XMIN YMIN XMAX YMAX (3D: XMIN YMIN ZMIN XMAX YMAX ZMAX); "
        "default: derived from each beacon's ranges",
    )
    g.add_argument("--beacon", action="append", metavar="ID", help="map only this beacon")
    _add_model_flags(g)
    g.add_argument(
        "--outliers",
        dest="outliers_spec",
        metavar="FRACTION|auto[:K]",
        help="tolerated outlier share, or auto[:K]: a budget tuned on each beacon's data, "
        "c_min + ceil(K sqrt(c_min + 1)) (K default 4) (default: 0.0)",
    )
    add_search_flags(g, include=[f for f in _FIELDS if f != "outlier_fraction"], help=_SEARCH_HELP)
    r = p.add_argument_group("run")
    r.add_argument("--config", metavar="FILE.toml", help="settings file ([map] for map options)")
    r.add_argument(
        "--jobs",
        type=int,
        metavar="N",
        help="beacons searched in parallel processes; 0: one per core (default: 1)",
    )
    r.add_argument(
        "--executor",
        choices=("process", "dask"),
        help="process (default: --jobs processes on this machine) or dask: a Dask "
        "LocalCluster of --jobs workers (default: one per core), or the cluster of --scheduler",
    )
    r.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="--executor dask: the address of a running Dask scheduler (tcp://host:8786)",
    )
    r.add_argument(
        "--fail-fast",
        action="store_true",
        help="stop at the first beacon whose search raises (default: record it as "
        "status error and map the others)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar and no table")


class _NoBar:
    """Stands in for the progress bar when none is shown (tqdm is not even imported)."""

    def set_postfix_str(self, text: str) -> None:
        """Ignore the beacon's name."""

    def update(self, n: int = 1) -> None:
        """Ignore the progress."""

    def close(self) -> None:
        """Nothing to close."""


def _progress(total: int, quiet: bool) -> Any:
    """A tqdm bar on stderr when it is a terminal and not ``quiet``, else a :class:`_NoBar`."""
    stream: IO[str] = sys.stderr
    if quiet or not stream.isatty():
        return _NoBar()
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: worker processes are forked
    return tqdm(total=total, desc="mapping", unit="beacon", file=stream, leave=False)


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse, before any work, outputs that cannot be written or would overwrite an input."""
    from sosbox.plugin_api import ConfigError, check_distinct, check_writable

    check_distinct(
        {"-o": args.output, "--plot": args.plot},
        {
            "MEASUREMENTS.csv": args.measurements,
            "--truth": args.truth,
            "--trajectory": args.trajectory,
            "--config": args.config,
            "--calibration": args.calibration,
        },
    )
    for flag, target in (("-o", args.output), ("--plot", args.plot)):
        if target:
            check_writable(target, flag)
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        raise ConfigError(f"--plot: {args.plot} must end in .png (the figure is a PNG)")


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
    parts = []
    for status, advice in _UNRESOLVED.items():
        ids = [b.id for b in result.beacons if b.status == status]
        if ids:
            parts.append(f"{status}: beacon{'s' * (len(ids) > 1)} {', '.join(ids)}: {advice}")
    if not parts:
        return None
    n = sum(b.status in _UNRESOLVED for b in result.beacons)
    return f"{n} of {len(result.beacons)} beacons have no resolved box; " + "; ".join(parts)


def run(args: argparse.Namespace) -> int:
    """Execute ``sosbox map``; returns the exit status (errors raise SosboxError)."""
    from sosbox.plugin_api import ConfigError, json_bytes, settings_overrides
    from sosbox_range import output
    from sosbox_range.config import ModelFlags, parse_outliers, resolve
    from sosbox_range.data import load_measurements, load_trajectory, load_truth
    from sosbox_range.executors import start_executor
    from sosbox_range.mapping import check_names, map_beacons

    check_outputs(args)
    fraction, auto_k = (
        (None, None) if args.outliers_spec is None else parse_outliers(args.outliers_spec)
    )
    model_flags = ModelFlags(
        args.model, args.scale_interval, args.scale, args.scale_resolution, args.calibration
    )
    settings_flags = {
        **settings_overrides(args),
        "outlier_fraction": fraction,
        "record_explored": True if args.plot else None,
    }
    data = load_measurements(args.measurements)
    cfg = resolve(
        settings_flags,
        args.config,
        error_bound=args.error_bound,
        box=args.box,
        jobs=args.jobs,
        beacons=args.beacon,
        method=args.method,
        model=model_flags,
        auto_outliers=auto_k,
        dim=data.dim,
        executor=args.executor,
        scheduler=args.scheduler,
        fail_fast=args.fail_fast or None,
    )
    check_names(
        cfg.options.settings,
        {"backend": "--backend", "split": "--split", "fallback_split": "--fallback-split"},
    )
    if cfg.options.box is not None and len(cfg.options.box[0]) != data.dim:
        raise ConfigError(
            f"--box: {2 * len(cfg.options.box[0])} numbers given but "
            f"{args.measurements} is {data.dim}D ({2 * data.dim} numbers needed)"
        )
    truth = load_truth(args.truth, data.dim) if args.truth else None
    trajectory = load_trajectory(args.trajectory) if args.trajectory else None
    selected = data.select(cfg.beacons)
    cfg.options.model.template(data.dim)  # built once here; pool workers fork from a warm server

    bar = _progress(len(selected.beacons), args.quiet)

    def advance(res: BeaconOutcome) -> None:
        bar.set_postfix_str(f"beacon {res.id}")
        bar.update(1)

    pool, close_pool = start_executor(
        cfg.executor, workers=cfg.jobs if cfg.jobs_given else None, scheduler=cfg.scheduler
    )
    try:
        result = map_beacons(
            data,
            cfg.options,
            truth=truth,
            beacons=cfg.beacons,
            jobs=cfg.jobs,
            executor=pool,
            fail_fast=cfg.fail_fast,
            on_result=advance,
            keep_search=bool(args.plot),  # the figure draws the explored boxes
        )
    finally:
        bar.close()
        close_pool()

    inputs = {
        "truth": args.truth,
        "trajectory": args.trajectory,
        "beacons": None if cfg.beacons is None else list(cfg.beacons),
        "jobs": cfg.jobs,
    }
    files: list[tuple[str, Writer]] = []
    if args.output:
        text = json_bytes(output.to_dict(result, inputs), "-o")

        def dump(fh: IO[bytes]) -> None:
            fh.write(text)

        files.append((args.output, dump))
    if args.plot:
        from sosbox_range.plot import save_figure

        positions = selected.robot_positions

        def draw(fh: IO[bytes]) -> None:
            save_figure(fh, result, positions, trajectory)

        files.append((args.plot, draw))
    output.write_together(files)
    _warn_failed(result)
    if not args.quiet:
        print(output.format_table(result))
    hint = unresolved_hint(result)
    if hint is not None:
        print(f"sosbox: hint: {hint}", file=sys.stderr)
        return 1
    return 0


def command() -> CliCommand:
    """The record registered through the ``sosbox_cli_commands`` hook."""
    from sosbox.plugin_api import CliCommand

    return CliCommand("map", HELP, configure, run)
