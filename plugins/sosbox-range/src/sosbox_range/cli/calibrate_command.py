"""``sosbox calibrate``: certify the range scale from beacons whose positions are surveyed.

A thin layer over :func:`sosbox_range.mapping.calibration.calibrate`; loaded at every
``sosbox`` start, so only argparse is imported at module level.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from sosbox.plugin_api import CliCommand, Settings
    from sosbox_range.mapping.calibration import BeaconScale, Calibration

__all__ = [
    "CALIBRATE_KEYS",
    "CalibrateOptions",
    "chosen_footer",
    "command",
    "configure",
    "format_table",
    "resolve",
    "run",
]

HELP = "certify the range scale s from ranges to beacons whose positions are surveyed"

#: The examples ending ``sosbox calibrate --help``.
EXAMPLES = """\
examples:
  D=plugins/sosbox-range/src/sosbox_range/data/plaza1   # the bundled data, in a checkout
  # certify s from two surveyed beacons, ranges within +-1 m, 8 % outliers tolerated
  sosbox calibrate $D/ranges.csv --beacons $D/beacons.csv --error-bound 1 \\
      --outliers 0.08 --beacon 5 --beacon 6 -o cal.json
  # a budget counted from the data; a surveyed beacon contradicting the others is dropped
  sosbox calibrate $D/ranges.csv --beacons $D/beacons.csv --error-bound 1 --outliers auto
  # the band too chosen from the surveyed beacons' residuals (and the budget auto)
  sosbox calibrate $D/ranges.csv --beacons $D/beacons.csv --error-bound auto -o cal.json
  # then map the other beacons with s confined to the certified interval
  sosbox map $D/ranges.csv --beacon 0 --model scale --error-bound 1 --outliers auto \\
      --calibration cal.json

Exit status: 0 an interval for s was certified; 2 bad input, or no majority of the
surveyed beacons agrees on a scale.
"""

#: The shared search flags that make sense for the 1-D search on s (``--outliers`` is its own).
_FLAGS = ("backend", "verify", "max_boxes", "time_budget", "on_backend_error")
_SEARCH_HELP = {"time_budget": "guard: seconds per beacon"}

#: The keys of the ``[calibrate]`` table of ``--config``: the flags' names.
CALIBRATE_KEYS = (
    "beacons",
    "trajectory",
    "error_bound",
    "scale_interval",
    "resolution",
    "beacon",
    "outliers",
    "min_beacons",
    "robust",
)


def configure(p: argparse.ArgumentParser) -> None:
    """Add the arguments of ``sosbox calibrate``."""
    from sosbox.plugin_api import add_search_flags, float_flag, int_flag
    from sosbox_range.cli.map_defaults import number_or_auto
    from sosbox_range.mapping.calibration import DEFAULT_RESOLUTION

    p.epilog = EXAMPLES
    p.add_argument(
        "measurements",
        metavar="RANGES.csv",
        help="range measurements, as for sosbox map: columns beacon_id, robot_x, robot_y, "
        "[robot_z,] range (metres); or t, beacon_id, range with --trajectory",
    )
    p.add_argument(
        "--beacons",
        metavar="SURVEYED.csv",
        help="surveyed beacon positions, columns beacon_id, x, y[, z] in metres, as --truth of "
        "sosbox map (default: none, required here or in --config)",
    )
    p.add_argument(
        "--trajectory",
        metavar="FILE.csv",
        help="robot path, columns t, x, y[, z] (seconds, metres): for a ranges file without "
        "robot positions (t, beacon_id, range) the positions are interpolated from it at each "
        "range's t, as for sosbox map (default: none)",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="CAL.json",
        help="write the calibration here, for sosbox map --calibration (default: none)",
    )
    p.add_argument(
        "--config",
        metavar="FILE.toml",
        help="settings file: search settings at top level, calibrate options under "
        "[calibrate] (the flags' names); flags override it (default: none)",
    )
    g = p.add_argument_group("calibration")
    g.add_argument(
        "--error-bound",
        type=number_or_auto,
        metavar="E|auto",
        help="scaled ranges are within +-E metres of the true distance: |s r - d| <= E; auto: "
        "E = 2 sigma + |centre| of the residuals at the surveyed positions (each beacon's own "
        "s), with --outliers auto unless given (default: none, required here or in --config)",
    )
    g.add_argument(
        "--scale-interval",
        type=float_flag,
        nargs=2,
        metavar=("LO", "HI"),
        help="search s in [LO, HI] (default: 0.8 1.2)",
    )
    g.add_argument(
        "--resolution",
        type=float_flag,
        metavar="W",
        help=f"split s down to intervals of width W (default: {DEFAULT_RESOLUTION:g})",
    )
    g.add_argument(
        "--beacon",
        action="append",
        metavar="ID",
        help="calibrate on this surveyed beacon (repeatable; default: every surveyed beacon)",
    )
    g.add_argument(
        "--outliers",
        dest="outliers_spec",
        metavar="FRACTION|auto[:K]",
        help="tolerated outlier share per beacon, or auto[:K]: c + ceil(K sqrt(c + 1)) with c "
        "the fewest ranges any s violates, counted exactly (K default 1) (default: 0.0; auto "
        "with --error-bound auto)",
    )
    g.add_argument(
        "--min-beacons",
        type=int_flag,
        metavar="N",
        help="the fewest surveyed beacons that must agree (default: 2, or 1 with one beacon)",
    )
    g.add_argument(
        "--no-robust",
        dest="robust",
        action="store_false",
        default=None,
        help="every beacon must agree: a contradiction is an error (default: off, the beacons "
        "contradicting the largest group that agrees are dropped)",
    )
    add_search_flags(g, include=_FLAGS, help=_SEARCH_HELP)
    p.add_argument("--quiet", action="store_true", help="no table (default: off)")


@dataclass(frozen=True)
class CalibrateOptions:
    """The resolved options of one ``sosbox calibrate`` run: defaults < ``[calibrate]`` < flags."""

    surveyed: str
    trajectory: str | None
    error_bound: float | Literal["auto"]
    scale_interval: tuple[float, float]
    resolution: float
    beacons: tuple[str, ...] | None
    settings: Settings
    auto_outliers: float | None
    min_beacons: int | None
    robust: bool


def _read_config(path: str | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """The top-level search settings and the ``[calibrate]`` table (a ``[map]`` table is let be)."""
    from sosbox.plugin_api import ConfigError, load_toml, unknown_name

    if path is None:
        return {}, {}
    search, sections = load_toml(path, sections=["calibrate", "map"])
    table = sections.get("calibrate", {})
    unknown = sorted(set(table) - set(CALIBRATE_KEYS))
    if unknown:
        head = f"{path}: unknown [calibrate] option {unknown[0]!r}"
        rest = f"valid: {', '.join(CALIBRATE_KEYS)}"
        raise ConfigError(unknown_name(head, unknown[0], CALIBRATE_KEYS, rest))
    return search, table


def _given(
    args: argparse.Namespace, table: Mapping[str, Any], config: str | None
) -> dict[str, Any]:
    """``[calibrate]`` key -> ``(value, source)``: the flag over the file's key."""
    flags = {
        "beacons": args.beacons,
        "trajectory": args.trajectory,
        "error_bound": args.error_bound,
        "scale_interval": args.scale_interval,
        "resolution": args.resolution,
        "beacon": args.beacon,
        "outliers": args.outliers_spec,
        "min_beacons": args.min_beacons,
        "robust": args.robust,
    }
    out: dict[str, Any] = {}
    for key, value in flags.items():
        if value is not None:
            out[key] = (value, "--no-robust" if key == "robust" else "--" + key.replace("_", "-"))
        elif key in table:
            out[key] = (table[key], f"{config} [calibrate] {key}")
    return out


def _path(given: Mapping[str, Any], key: str, required: bool) -> str | None:
    from sosbox.plugin_api import ConfigError

    if key not in given:
        if required:
            raise ConfigError(f"sosbox calibrate needs --{key} (or {key} under [calibrate])")
        return None
    value, source = given[key]
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{source}: must be a file path, got {value!r}")
    return value


def _error_bound(given: Mapping[str, Any]) -> float | Literal["auto"]:
    """The band ``E``: a number >= 0, or ``auto``.

    ``auto`` is chosen from the data by :func:`calibrate`
    (:func:`~sosbox_range.mapping.calibration_band.choose_band`), once the
    measurements and the surveyed positions are read.
    """
    from sosbox.plugin_api import ConfigError
    from sosbox_range.mapping.calibration import AUTO
    from sosbox_range.models.range_models import ScaledRange

    if "error_bound" not in given:
        raise ConfigError("sosbox calibrate needs --error-bound (or error_bound under [calibrate])")
    value, source = given["error_bound"]
    if value == AUTO:
        return AUTO
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{source}: the error bound must be a number or auto, got {value!r}")
    try:
        return ScaledRange(float(value)).error_bound
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _scale_interval(given: Mapping[str, Any], e: float) -> tuple[float, float]:
    from sosbox.plugin_api import ConfigError
    from sosbox_range.models.range_models import ScaledRange

    value, source = given.get("scale_interval", ((0.8, 1.2), "--scale-interval"))
    try:
        lo, hi = (float(v) for v in value if not isinstance(v, bool))
    except (TypeError, ValueError):
        raise ConfigError(f"{source}: needs two numbers LO HI, got {value!r}") from None
    try:
        return ScaledRange(e, (lo, hi)).scale_interval
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _outliers(given: Mapping[str, Any], auto_band: bool) -> tuple[float | None, float | None]:
    """``(fraction, K)`` of ``--outliers FRACTION|auto[:K]`` (``auto``: K = 1), one of them None.

    Not given: ``auto`` with a chosen band (``auto_band``), else both None (the default fraction).
    """
    from sosbox.plugin_api import ConfigError
    from sosbox_range.cli.map_config import parse_outliers
    from sosbox_range.mapping.calibration import AUTO_K

    if "outliers" not in given:
        return (None, AUTO_K) if auto_band else (None, None)
    value, source = given["outliers"]
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value), None
    if value == "auto":
        return None, AUTO_K
    if not isinstance(value, str):
        raise ConfigError(f"{source}: expected a fraction, auto or auto:K, got {value!r}")
    try:
        return parse_outliers(value)
    except ConfigError as exc:
        raise ConfigError(str(exc).replace("--outliers", source, 1)) from None


def _settings(search: Mapping[str, Any], args: argparse.Namespace, config: str | None) -> Settings:
    from sosbox.plugin_api import (
        Settings,
        apply_overrides,
        check_backend_options,
        settings_overrides,
    )

    settings = Settings.from_mapping(search, source=str(config)) if search else Settings()
    settings = apply_overrides(settings, settings_overrides(args))
    check_backend_options(settings)
    return settings


def _with_fraction(
    settings: Settings, given: Mapping[str, Any], fraction: float | None
) -> Settings:
    from sosbox.plugin_api import ConfigError

    if fraction is None:
        return settings
    label = given["outliers"][1]
    try:
        return settings.updated({"outlier_fraction": fraction}, source=label)
    except ConfigError as exc:
        raise ConfigError(f"{label}: {exc}") from None


def resolve(args: argparse.Namespace) -> CalibrateOptions:
    """The run's options: defaults < ``--config`` (top level, ``[calibrate]``) < flags.

    Raises
    ------
    ConfigError
        (one line, naming the flag or the file's key) A missing or invalid option.
    """
    from sosbox.plugin_api import ConfigError, positive
    from sosbox_range.mapping.calibration import DEFAULT_RESOLUTION

    search, table = _read_config(args.config)
    given = _given(args, table, args.config)
    e = _error_bound(given)
    interval = _scale_interval(given, 0.0 if isinstance(e, str) else e)
    width, source = given.get("resolution", (DEFAULT_RESOLUTION, "--resolution"))
    wanted = "a finite number > 0"
    resolution = positive(width, f"{source}:", wanted=wanted, bound=wanted, is_normal=True)
    ids, source = given.get("beacon", (None, "--beacon"))
    if ids is not None and (
        not isinstance(ids, list) or not all(isinstance(b, str | int) for b in ids)
    ):
        raise ConfigError(f"{source}: must be a list of beacon ids, got {ids!r}")
    fraction, k = _outliers(given, auto_band=isinstance(e, str))
    settings = _with_fraction(_settings(search, args, args.config), given, fraction)
    least, source = given.get("min_beacons", (None, "--min-beacons"))
    if least is not None and (isinstance(least, bool) or not isinstance(least, int) or least < 1):
        raise ConfigError(f"{source}: must be an integer >= 1, got {least!r}")
    robust, source = given.get("robust", (True, "--no-robust"))
    if not isinstance(robust, bool):
        raise ConfigError(f"{source}: must be true or false, got {robust!r}")
    return CalibrateOptions(
        surveyed=str(_path(given, "beacons", required=True)),
        trajectory=_path(given, "trajectory", required=False),
        error_bound=e,
        scale_interval=interval,
        resolution=resolution,
        beacons=None if ids is None else tuple(str(b) for b in ids),
        settings=settings,
        auto_outliers=k,
        min_beacons=least,
        robust=robust,
    )


def _interval(b: BeaconScale) -> str:
    if b.lo is None or b.hi is None:
        return f"{'-':>10}  {'-':>10}  {'-':>9}"
    return f"{b.lo:10.6f}  {b.hi:10.6f}  {b.hi - b.lo:9.6f}"


def format_table(cal: Calibration) -> str:
    """The per-beacon intervals, the beacons dropped and the intersection, as text."""
    auto = any(b.fewest_violated is not None for b in cal.per_beacon)
    head = f"{'beacon':>8}  {'lo':>10}  {'hi':>10}  {'width':>9}  {'N':>5}"
    lines = [head + ("  fewest" if auto else "") + "  outl  pieces  kept"]
    for b in cal.per_beacon:
        fewest = f"  {b.fewest_violated:6d}" if b.fewest_violated is not None else ""
        lines.append(
            f"{b.id:>8}  {_interval(b)}  {b.n_measurements:5d}{fewest}  "
            f"{b.outliers_tolerated:4d}  {b.pieces:6d}  {'yes' if b.kept else 'no'}"
        )
    for d in cal.dropped:
        lines.append(f"dropped beacon {d.id}: {d.why}")
    lo_by, hi_by = cal.bounded_by
    lines.append(
        f"scale in [{cal.lo:.6f}, {cal.hi:.6f}] (width {cal.width:.6f}; "
        f"lo from beacon {lo_by}, hi from beacon {hi_by})"
    )
    return "\n".join(lines + chosen_footer(cal))


def chosen_footer(cal: Calibration) -> list[str]:
    """The band chosen from the data and the guarantee conditional on it (empty: band given)."""
    if cal.chosen is None:
        return []
    e = cal.chosen.value
    s_lo, s_hi = cal.settings["scale_interval"]
    budgets = "budget chosen from the data (fewest + margin)" if cal.settings["outliers"] else ""
    on = f"the chosen band E = {e:g} m" + (f" and each beacon's {budgets}" if budgets else "")
    return [
        f"band chosen from the surveyed beacons: E = {e:g} m ({cal.chosen.how})",
        f"guarantee, conditional on {on}: every s in [{s_lo:g}, {s_hi:g}] at which each kept "
        f"beacon has at most its outl ranges outside +-{e:g} m of s r - |x - p| lies in "
        f"[{cal.lo:.6f}, {cal.hi:.6f}]",
    ]


def run(args: argparse.Namespace) -> int:
    """Execute ``sosbox calibrate``; returns the exit status (errors raise SosboxError)."""
    from sosbox.plugin_api import check_distinct, check_writable, json_bytes, write_atomically
    from sosbox_range.cli.map_report import warn_outside_span
    from sosbox_range.io.measurements import load_measurements, load_truth
    from sosbox_range.mapping.calibration import calibrate

    inputs = {
        "RANGES.csv": args.measurements,
        "--beacons": args.beacons,
        "--trajectory": args.trajectory,
        "--config": args.config,
    }
    check_distinct({"-o": args.output}, inputs)
    if args.output:
        check_writable(args.output, "-o")
    opts = resolve(args)
    check_distinct(
        {"-o": args.output}, {"--beacons": opts.surveyed, "--trajectory": opts.trajectory}
    )
    data = load_measurements(args.measurements, trajectory=opts.trajectory)
    warn_outside_span(data, opts.trajectory)
    surveyed = load_truth(opts.surveyed, data.dim)
    cal = calibrate(
        data,
        surveyed,
        error_bound=opts.error_bound,
        outlier_fraction=opts.settings.outlier_fraction,
        scale_interval=opts.scale_interval,
        beacons=opts.beacons,
        resolution=opts.resolution,
        settings=opts.settings,
        auto_outliers=opts.auto_outliers,
        robust=opts.robust,
        min_beacons=opts.min_beacons,
    )
    for b in cal.per_beacon:
        if not b.complete:
            print(
                f"sosbox: warning: beacon {b.id!r}: a guard stopped the search; "
                "its interval holds unfinished leaves",
                file=sys.stderr,
            )
    for d in cal.dropped:
        print(f"sosbox: warning: surveyed beacon {d.id!r} dropped: {d.why}", file=sys.stderr)
    if args.output:
        written = {"measurements": args.measurements, "surveyed": opts.surveyed}
        if opts.trajectory:
            written["trajectory"] = opts.trajectory
        write_atomically(args.output, json_bytes(cal.to_dict(written), "-o"))
    if not args.quiet:
        print(format_table(cal))
    return 0


def command() -> CliCommand:
    """The record registered through the ``sosbox_cli_commands`` hook."""
    from sosbox.plugin_api import CliCommand

    return CliCommand("calibrate", HELP, configure, run)
