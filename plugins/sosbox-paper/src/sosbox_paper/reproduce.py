"""``sosbox reproduce``: rerun the reference paper's experiments and report them.

:func:`reproduce` runs the experiments of :mod:`sosbox_paper.runs` (Tables
1-4, then the outlier sweep of Figures 10-11) and writes the markdown report
with our numbers beside the paper's, the figures and ``results.json``
(:mod:`sosbox_paper.report`)::

    sosbox reproduce --out docs/reproduction          # full, about 15 s on 2 cores
    sosbox reproduce --quick --out /tmp/repro         # reduced, for CI

Loaded at every ``sosbox`` start (to add the subcommand), so only argparse is
imported at module level.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sosbox.plugin_api import CliCommand
    from sosbox_paper.runs import Reproduction

__all__ = ["command", "configure", "reproduce", "run"]

HELP = "rerun the reference paper's Tables 1-4 and Figures 2-11 and write a report"
Progress = Callable[[str], None]


def reproduce(
    out: str | Path, quick: bool = False, progress: Progress | None = None
) -> Reproduction:
    """Run everything and write the report, figures and ``results.json`` into ``out``."""
    from sosbox_paper.report import write_report
    from sosbox_paper.runs import Reproduction, ReproductionConfig, run_sweep, run_tables

    cfg = ReproductionConfig.create(quick)
    started = time.perf_counter()
    tables = run_tables(cfg, progress)
    t_tables = time.perf_counter() - started
    sweep = run_sweep(cfg, progress)
    t_sweep = time.perf_counter() - started - t_tables
    repro = Reproduction(cfg, tables, sweep, {"tables": t_tables, "sweep": t_sweep})
    t_report = time.perf_counter()
    repro.elapsed["report"] = 0.0
    repro.elapsed["total"] = time.perf_counter() - started
    repro.files = write_report(Path(out), repro)
    repro.elapsed["report"] = time.perf_counter() - t_report
    repro.elapsed["total"] = time.perf_counter() - started
    return repro


# --------------------------------------------------------------------------- CLI


#: The examples ending ``sosbox reproduce --help``.
EXAMPLES = """\
examples:
  sosbox reproduce --quick --out /tmp/reproduction   # reduced run, a few seconds
  sosbox reproduce                                   # the full run, into ./reproduction
  sosbox reproduce --out docs/reproduction --quiet   # refresh the committed report
"""


def configure(p: argparse.ArgumentParser) -> None:
    """Add the arguments of ``sosbox reproduce``."""
    p.epilog = EXAMPLES
    p.add_argument(
        "--quick",
        action="store_true",
        help="reduced run for CI (under a minute): outlier shares 0 and 10 %% only "
        "(default: off, the full run)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default="reproduction",
        help="directory for report.md, the figures and results.json "
        "(default: reproduction, in the current directory)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines (default: off)")


def run(args: argparse.Namespace) -> int:
    """Execute ``sosbox reproduce``."""
    out = Path(args.out)
    repro = reproduce(out, quick=args.quick, progress=None if args.quiet else print)
    report = out / "report.md"
    e = repro.elapsed
    print(
        f"wrote {report} and {len(repro.files) - 1} other files; total time {e['total']:.1f} s "
        f"(tables {e['tables']:.1f} s, sweep {e['sweep']:.1f} s, report {e['report']:.1f} s)"
    )
    return 0


def command() -> CliCommand:
    """The record registered through the ``sosbox_cli_commands`` hook."""
    from sosbox.plugin_api import CliCommand

    return CliCommand("reproduce", HELP, configure, run)
