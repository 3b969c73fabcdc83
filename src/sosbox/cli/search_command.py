"""``sosbox search FAMILY PARAMETERS.csv --box ...``: any registered family from the shell.

Registered as a built-in through the ``sosbox_cli_commands`` hook, like a
plugin's command.  Settings: defaults < ``--config FILE.toml`` < flags.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections import Counter
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from sosbox.cli.progress import add_verbosity_flags
from sosbox.cli.search_flags import (
    add_search_flags,
    apply_overrides,
    float_flag,
    settings_overrides,
)
from sosbox.plugins.records import CliCommand

if TYPE_CHECKING:
    from sosbox.engine.result import SearchResult

__all__ = ["command"]

HELP = "search a registered constraint family over a box, from a CSV of measurement parameters"

#: The examples ending ``sosbox search --help`` (range2d comes with the range plugin).
EXAMPLES = """\
examples:
  # three ranges (metres) from robot positions px, py: the parameters of range2d
  printf 'px,py,r\\n0,0,5\\n10,0,8.0623\\n5,8,4.4721\\n' > ranges.csv
  sosbox search range2d ranges.csv --box -20 -20 20 20 --min-size 0.01
  # tolerate one outlier in three, write the result with every leaf as JSON
  sosbox search range2d ranges.csv --box -20 -20 20 20 --outliers 0.34 -o result.json --leaves
  # settings from a file (top-level keys, [backend_options.NAME]), a flag on top
  sosbox search range2d ranges.csv --box -20 -20 20 20 --config settings.toml --backend scs

Exit status: 0 the best box is resolved; 1 it is a dead end or unfinished, or no box
is consistent (a hint line says what to try); 2 bad input or configuration.
"""


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the command's arguments."""
    parser.epilog = EXAMPLES
    parser.add_argument(
        "family", metavar="FAMILY", help="registered constraint family (see `sosbox plugins`)"
    )
    parser.add_argument(
        "parameters",
        metavar="PARAMETERS.csv",
        help="header row naming the family's parameters (e.g. px,py,r for range2d), then one "
        "row per measurement; other columns are ignored",
    )
    parser.add_argument(
        "--box", nargs="+", type=float_flag, required=True, metavar="N",
        help="initial box, in the units of the family's unknowns: the n lower corner "
        "coordinates, then the n upper ones (required)",
    )  # fmt: skip
    parser.add_argument(
        "-o",
        "--output",
        metavar="RESULT.json",
        help="write the result (settings, clusters, counters) as JSON here "
        "(default: none, the summary only)",
    )
    parser.add_argument(
        "--config",
        metavar="FILE.toml",
        help="settings file: top-level settings and [backend_options.NAME] tables; "
        "flags override it (default: none, the built-in defaults)",
    )
    add_search_flags(parser.add_argument_group("search settings"))
    parser.add_argument(
        "--leaves", action="store_true", help="include every leaf in the JSON (default: off)"
    )
    add_verbosity_flags(parser, "no progress line and no summary (-o and the exit status remain)")


def run(args: argparse.Namespace) -> int:
    """Resolve the settings, read the parameters, search, report."""
    from sosbox.api import check_backend_options, resolve_family, search
    from sosbox.cli.files import (
        check_distinct,
        check_writable,
        json_bytes,
        read_parameters,
        write_atomically,
    )
    from sosbox.cli.progress import ProgressDisplay, console, verbosity
    from sosbox.core.box import Box
    from sosbox.core.numbers import normal
    from sosbox.core.settings import Settings, load_toml
    from sosbox.errors import ConfigError
    from sosbox.plugins.manager import get_registry

    if args.output:
        check_distinct(
            {"-o": args.output}, {"PARAMETERS.csv": args.parameters, "--config": args.config}
        )
        check_writable(args.output, "-o")
    settings = Settings()
    if args.config:
        table, _ = load_toml(args.config)
        settings = Settings.from_mapping(table, source=args.config)
    settings = apply_overrides(settings, settings_overrides(args))
    registry = get_registry()
    check_backend_options(settings, registry)
    family = resolve_family(args.family, registry)
    if len(args.box) != 2 * family.dim:
        raise ConfigError(
            f"--box: {len(args.box)} numbers given, family {family.name!r} has {family.dim} "
            f"unknowns ({', '.join(family.variables)}): {2 * family.dim} numbers needed"
        )
    try:
        box = Box.from_bounds(args.box[: family.dim], args.box[family.dim :])
    except ConfigError as exc:
        raise ConfigError(f"--box: {exc}") from None
    for corner in args.box:
        normal(corner, "--box: corner")
    theta = read_parameters(args.parameters, family.parameters)
    level = verbosity(args)
    logger = logging.getLogger("sosbox.search")
    with (
        console(level) as handler,
        ProgressDisplay(logger, level, desc=family.name, handler=handler) as shown,
    ):
        result = search(
            family, theta, box, settings=settings, registry=registry, progress=shown.level
        )
        logger.info(
            "%s: stop %s, %d leaves, %d tests in %.2f s",
            family.name, result.stop_reason, result.n_leaves, result.stats.tests, result.elapsed,
        )  # fmt: skip
        logger.debug("counters: %s; backend: %s", vars(result.stats), result.backend_info)
    if args.output:
        doc: dict[str, Any] = result.to_dict(include_leaves=args.leaves)
        doc["inputs"] = {"family": args.family, "parameters": args.parameters}
        write_atomically(args.output, json_bytes(doc, "-o"))
    kind = _summary(family.name, result, print if not args.quiet else _silent)
    hint = _HINTS.get(kind)
    if hint is not None:
        print(f"sosbox: hint: {hint}", file=sys.stderr)
        return 1
    return 0


def _summary(name: str, result: SearchResult, say: Callable[[str], object]) -> str:
    """Say the result in a few lines; return the best cluster's kind (``"empty"``: none)."""
    best = result.best
    tolerated = result.outliers_tolerated
    say(f"{name}: {result.n_measurements} measurements, {tolerated} tolerated as outliers")
    if best is None:
        say("no box is consistent with the measurements")
        kind = "empty"
    else:
        kind = result.cluster_kind(best)
        label = "best box" if kind == "resolved" else f"best box ({kind.replace('_', ' ')})"
        say(f"{label}: lo={list(best.lo)} hi={list(best.hi)} size={best.size:.6g}")
        kinds = Counter(result.cluster_kind(c) for c in result.clusters)
        counted = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in sorted(kinds.items()))
        say(f"clusters: {len(result.clusters)} ({counted}), leaves: {result.n_leaves}")
    say(f"stop: {result.stop_reason}; {result.stats.tests} tests in {result.elapsed:.3f} s")
    return kind


def _silent(text: str) -> None:
    """Say nothing (``-q``)."""


#: What to try when the best cluster is not resolved (exit status 1).
_HINTS = {
    "empty": "no box is consistent with all but the tolerated measurements: tolerate more "
    "(--outliers) or check the measurements and the box",
    "dead_end": "the best box is a dead end (none of its sub-boxes survived, it is above "
    "--min-size): tolerate more outliers (--outliers) or allow a larger --min-size",
    "unfinished": "a guard stopped the search before --min-size: raise --max-boxes or "
    "--time-budget, or allow a larger --min-size",
}


def command() -> CliCommand:
    """The record registered through the ``sosbox_cli_commands`` hook."""
    return CliCommand("search", HELP, configure, run)
