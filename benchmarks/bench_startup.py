"""Start-up cost of the ``sosbox`` command: what a command costs besides its search.

    python benchmarks/bench_startup.py [--runs N] [--no-imports]

Each command runs ``N`` times (default 10) as a new process; the table gives
the median wall time (min in brackets):

1. ``sosbox --version`` (no plugin loaded);
2. ``sosbox plugins`` (every plugin discovered and listed);
3. ``sosbox map`` on one beacon of Plaza1 (beacon 0, 902 ranges; outliers
   0.1, error bound 4 m; JSON output, no figure, ``--quiet``), with its search
   time (the JSON's ``timing.total``), the time outside the search (wall
   minus search, per run) and the ratio wall / search.

The targets are checked on the medians (MET / NOT MET).  Unless
``--no-imports``, one more ``sosbox map`` run with ``python -X importtime``
shows where the import time goes: the time spent in each package's own
modules (nested imports of other packages not counted twice).  The machine's
load average (``os.getloadavg``) is printed before and after: the figures
mean little on a busy machine.

Bytecode: the runs write and use compiled bytecode in a temporary
``PYTHONPYCACHEPREFIX`` (the first, untimed run fills it), whatever
``PYTHONDONTWRITEBYTECODE`` says, so that the figures are those of an
installation with its bytecode cached, not of compiling every module anew.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from sosbox_range.io.measurements import plaza1

BEACON = "0"
MAP_FLAGS = ["--beacon", BEACON, "--model", "range", "--outliers", "0.1", "--error-bound", "4"]
MAP_FLAGS += ["--quiet"]
#: (label, limit in seconds or as a ratio, unit)
TARGETS = {
    "version": ("sosbox --version", 0.3, "s"),
    "plugins": ("sosbox plugins", 1.0, "s"),
    "outside": ("sosbox map: time outside the search", 0.7, "s"),
    "ratio": ("sosbox map: wall / search", 2.0, "x"),
}
_IMPORT_LINE = re.compile(r"^import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)$")


def sosbox_command() -> list[str]:
    """The installed ``sosbox`` script beside this Python, else ``python -m sosbox.cli.main``."""
    script = Path(sys.executable).with_name("sosbox")
    return [str(script)] if script.exists() else [sys.executable, "-m", "sosbox.cli.main"]


#: The environment of every run (bytecode cached in a temporary prefix, see main()).
ENV = dict(os.environ)


def timed(args: list[str]) -> float:
    """Wall time of one run of ``args`` (output discarded; a failure raises)."""
    t0 = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, env=ENV)
    return time.perf_counter() - t0


def map_args(out: Path) -> list[str]:
    return [*sosbox_command(), "map", str(plaza1().ranges), *MAP_FLAGS, "-o", str(out)]


def map_run(out: Path) -> tuple[float, float]:
    """``(wall, search)`` of one ``sosbox map`` run; search is the JSON's ``timing.total``."""
    wall = timed(map_args(out))
    search = float(json.loads(out.read_text(encoding="utf-8"))["timing"]["total"])
    return wall, search


def import_times(out: Path) -> dict[str, float]:
    """Seconds spent in each top-level package's own modules during one ``sosbox map``."""
    env = {**ENV, "PYTHONPROFILEIMPORTTIME": "1"}
    proc = subprocess.run(
        map_args(out), check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env
    )
    spent: dict[str, float] = defaultdict(float)
    for line in proc.stderr.decode(errors="replace").splitlines():
        match = _IMPORT_LINE.match(line)
        if match:
            spent[match.group(4).split(".")[0]] += int(match.group(1)) * 1e-6
    return dict(spent)


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f} (1, 5, 15 min; {os.cpu_count()} cores)"


def verdict(key: str, value: float) -> str:
    label, limit, unit = TARGETS[key]
    mark = "MET" if value <= limit else "NOT MET"
    return f"  {label:<40} {value:7.3f} {unit}  <= {limit:g} {unit}  {mark}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="runs of each command")
    parser.add_argument("--no-imports", action="store_true", help="skip the import breakdown")
    args = parser.parse_args()
    command = sosbox_command()
    print(f"sosbox start-up, median of {args.runs} runs (min in brackets): {' '.join(command)}")
    print(f"load average before: {load()}")
    with tempfile.TemporaryDirectory() as tmp:
        ENV.pop("PYTHONDONTWRITEBYTECODE", None)
        ENV["PYTHONPYCACHEPREFIX"] = str(Path(tmp) / "pycache")
        out = Path(tmp) / "map.json"
        map_run(out)  # untimed: compiles the bytecode, warms the file cache
        timed([*command, "plugins"])
        version = sorted(timed([*command, "--version"]) for _ in range(args.runs))
        plugins = sorted(timed([*command, "plugins"]) for _ in range(args.runs))
        runs = [map_run(out) for _ in range(args.runs)]
        imports = {} if args.no_imports else import_times(out)
    walls = sorted(w for w, _ in runs)
    searches = sorted(s for _, s in runs)
    outside = sorted(w - s for w, s in runs)
    ratios = sorted(w / s for w, s in runs)
    med = statistics.median
    print()
    head = f"{'wall s':>8} {'[min]':>9} {'search s':>10} {'outside s':>10} {'x':>6}"
    print(f"  {'command':<40} {head}")
    print(f"  {'sosbox --version':<40} {med(version):8.3f} [{version[0]:7.3f}]")
    print(f"  {'sosbox plugins':<40} {med(plugins):8.3f} [{plugins[0]:7.3f}]")
    print(
        f"  {f'sosbox map (Plaza1 beacon {BEACON}, no plot)':<40} {med(walls):8.3f} "
        f"[{walls[0]:7.3f}] {med(searches):10.3f} {med(outside):10.3f} {med(ratios):6.2f}"
    )
    print()
    print("targets (medians):")
    print(verdict("version", med(version)))
    print(verdict("plugins", med(plugins)))
    print(verdict("outside", med(outside)))
    print(verdict("ratio", med(ratios)))
    if imports:
        total = sum(imports.values())
        print()
        print(f"imports of one sosbox map run: {total:.3f} s; by package (own modules only):")
        top = sorted(imports.items(), key=lambda kv: -kv[1])[:12]
        for name, seconds in top:
            print(f"  {name:<24} {seconds:7.3f} s")
    print()
    print(f"load average after:  {load()}")


if __name__ == "__main__":
    main()
