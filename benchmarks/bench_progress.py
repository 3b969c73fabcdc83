"""What in-search progress costs: one Plaza1 beacon searched with and without it.

Each Plaza1 beacon (``--outliers 0.1 --error-bound 4``, the default minimum
size) is searched ``--repeat`` times in each mode, interleaved, and the median
search time of each mode is printed with the time spent reporting progress
inside the search (the engine's tally and the callback, timed around each
report): in total, per level and as a share of the search.  That share is
the overhead; the difference between the modes' search times is mostly noise
on a shared machine (a few per cent run to run), larger than the cost:

* ``none``: no callback (what ``sosbox map`` does off a terminal);
* ``callback``: a callback that keeps the reports (the engine's own cost:
  a :class:`~sosbox.engine.progress.LevelReport` per level);
* ``bar``: the terminal display, a tqdm bar on a stream that says it is a
  terminal, its postfix redrawn after every level (``sosbox map`` on a terminal);
* ``-v``: the bar and one log line per level (``sosbox map -v`` on a terminal).

Run ``python benchmarks/bench_progress.py`` (about 30 s) or
``python benchmarks/bench_progress.py --beacon 0 --repeat 21 --min-size 0.01``.
"""

from __future__ import annotations

import argparse
import io
import logging
import statistics
import time
from collections.abc import Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext

import sosbox.engine.levels as levels_module
from sosbox.cli.progress import ProgressDisplay, console
from sosbox.engine.leaves import LeafSet
from sosbox.engine.progress import LevelReport, LevelTally, ProgressCallback
from sosbox_range.io.measurements import BeaconData, load_measurements, plaza1
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.search import search_beacon

MODES = ("none", "callback", "bar", "-v")


class _Terminal(io.StringIO):
    """A stream that says it is a terminal (what tqdm writes is kept in memory)."""

    def isatty(self) -> bool:
        return True


class _TimedTally(LevelTally):
    """A :class:`LevelTally` that adds the time of each report (tally and callback) up."""

    spent = 0.0

    def report(self, leaves: Sequence[LeafSet], alive: int) -> None:
        started = time.perf_counter()
        super().report(leaves, alive)
        _TimedTally.spent += time.perf_counter() - started


@contextmanager
def _display(verbosity: int) -> Iterator[ProgressCallback]:
    stream = _Terminal()
    log = logging.getLogger("sosbox.range")
    with (
        console(verbosity, stream) as handler,
        ProgressDisplay(log, verbosity, total=1, desc="mapping", handler=handler) as shown,
    ):
        yield lambda report: shown.level(report, "beacon 0")


def _mode(name: str) -> AbstractContextManager[ProgressCallback | None]:
    if name == "none":
        return nullcontext(None)
    if name == "callback":
        kept: list[LevelReport] = []
        return nullcontext(kept.append)
    return _display(1 if name == "-v" else 0)


def _time(beacon: BeaconData, options: MapOptions, mode: str) -> tuple[float, float]:
    """Seconds of one search in ``mode``, and of that the seconds spent reporting progress."""
    with _mode(mode) as progress:
        _TimedTally.spent = 0.0
        started = time.perf_counter()
        search_beacon(beacon, options, progress=progress)
        return time.perf_counter() - started, _TimedTally.spent


def main(argv: list[str] | None = None) -> int:
    """Print one markdown row per beacon and mode."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beacon", action="append", help="Plaza1 beacon id (default: all)")
    parser.add_argument("--repeat", type=int, default=11, help="runs per mode (default: 11)")
    parser.add_argument("--min-size", type=float, help="stop splitting at this area (m^2)")
    args = parser.parse_args(argv)
    data = load_measurements(plaza1().ranges)
    sizes = {} if args.min_size is None else {"min_size": args.min_size}
    options = MapOptions.create(error_bound=4.0, outlier_fraction=0.1, **sizes)
    beacons = [data.beacon(b) for b in args.beacon] if args.beacon else list(data.beacons)
    levels_module.LevelTally = _TimedTally  # type: ignore[misc]
    size = options.settings.min_size
    print(f"median of {args.repeat} runs per mode (Plaza1, outliers 0.1, E = 4 m, ", end="")
    print(f"min size {size:g} m^2)\n")
    print("| beacon | levels | mode | search (s) | in progress (ms) | per level (us) | share |")
    print("|--------|-------:|------|-----------:|-----------------:|---------------:|------:|")
    for beacon in beacons:
        levels = search_beacon(beacon, options).stats["levels"]
        runs: dict[str, list[tuple[float, float]]] = {m: [] for m in MODES}
        for _ in range(args.repeat):
            for mode in MODES:
                runs[mode].append(_time(beacon, options, mode))
        for mode in MODES:
            search = statistics.median(t for t, _ in runs[mode])
            spent = statistics.median(p for _, p in runs[mode])
            print(
                f"| {beacon.id} | {levels} | {mode} | {search:.4f} | {1e3 * spent:.3f} | "
                f"{1e6 * spent / levels:.0f} | {100 * spent / search:.2f} % |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
