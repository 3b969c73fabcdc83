"""Kill the fork server and a worker of ``sosbox map --jobs 2`` at random times; check each run.

    python benchmarks/bench_pool_faults.py [--tries 10] [--beacons 24] [--window 2.5] [--seed 1]

Each try runs ``sosbox map`` as a real process on the seeded synthetic set of
``benchmarks/synthetic_beacons.py`` (``--model scale``, ``--jobs 2``, ``-o
FILE.json``; every second try with ``--fail-fast``) and kills with SIGKILL,
as the out-of-memory killer does, the pool's fork server and one of its
workers, each at a random time within ``--window`` seconds of the fork
server's appearance (drawn from ``--seed``).  It prints per try the kill
times, how many fork servers the run started, the exit status, the wall
time, the beacons ok and failed, and the problems found: a run that does not
end within :data:`GUARD` seconds, a status other than 0 or 1, a traceback or
another stderr line than a failed beacon's warning and the hint, a beacon
missing, a failed beacon with a box, or any other beacon that differs from
an undisturbed run's.  ``tests`` run two tries of it
(``plugins/sosbox-range/tests/parallel/test_pool_faults.py``).

Linux only: the processes are found in ``/proc``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import synthetic_beacons

#: Seconds a run may take before it counts as hung (and is killed).
GUARD = 60.0
#: What a fork server's (and its children's) command line contains.
FORKSERVER = "from multiprocessing.forkserver import main"
SOSBOX = str(Path(sys.executable).with_name("sosbox"))


@dataclass(frozen=True)
class Try:
    """One run: what was killed when (seconds from the start), how it ended, what it wrote."""

    kills: list[tuple[str, float | None]]
    servers: int
    status: int | None
    wall: float
    stderr: str
    beacons: list[dict[str, Any]] | None
    fail_fast: bool = False


def write_data(directory: Path, beacons: int, seed: int = 12) -> Path:
    """The synthetic ranges file of ``beacons`` beacons in ``directory``."""
    ranges, _ = synthetic_beacons.write(synthetic_beacons.generate(beacons, seed), directory)
    return ranges


def argv(ranges: Path, out: Path, fail_fast: bool = False) -> list[str]:
    """The ``sosbox map`` command of every run."""
    flags = ["--error-bound", str(synthetic_beacons.ERROR), "--outliers", "0.2"]
    extra = ["--fail-fast"] if fail_fast else []
    map_flags = ["--model", "scale", *flags, "--jobs", "2", "-q", "-o", str(out)]
    return [SOSBOX, "map", str(ranges), *map_flags, *extra]


def _stat(pid: int) -> tuple[int, int] | None:
    """``(parent pid, start time in clock ticks)`` of ``pid``, None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return int(fields[1]), int(fields[19])


def cmdline(pid: int) -> str:
    """The command line of ``pid``, its arguments joined by spaces ("" if it is gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def children_of(pid: int) -> list[int]:
    """The pids of the children of ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (stat := _stat(int(entry.name))) and stat[0] == pid:
            found.append(int(entry.name))
    return found


class Killer(threading.Thread):
    """Kill the fork server and a worker of the process ``root`` at the times of ``plan``.

    ``plan`` holds ``(what, seconds)``, ``what`` ``forkserver`` or ``worker``,
    the seconds counted from the first fork server seen.  A worker to kill is
    one seen as a fork server's child and still alive (the same start time):
    after its fork server died it is nobody's child here any more.  A kill
    due before any worker exists waits for one.
    """

    def __init__(self, root: int, plan: list[tuple[str, float]], seed: int) -> None:
        super().__init__(daemon=True)
        self.root, self.plan, self.rng = root, sorted(plan, key=lambda p: p[1]), random.Random(seed)
        self.started = time.monotonic()
        self.done = threading.Event()
        self.kills: list[tuple[str, float | None]] = []
        self.servers: set[tuple[int, int]] = set()
        self.workers: set[tuple[int, int]] = set()

    def _look(self) -> list[int]:
        """Record the fork servers and workers alive now; the fork servers' pids."""
        servers = [p for p in children_of(self.root) if FORKSERVER in cmdline(p)]
        for server in servers:
            if (stat := _stat(server)) is not None:
                self.servers.add((server, stat[1]))
            for worker in children_of(server):
                if (stat := _stat(worker)) is not None:
                    self.workers.add((worker, stat[1]))
        return servers

    def _alive_workers(self) -> list[int]:
        return [pid for pid, start in self.workers if (s := _stat(pid)) and s[1] == start]

    def run(self) -> None:
        first = None
        todo = list(self.plan)
        while todo and not self.done.wait(0.01):
            servers = self._look()
            now = time.monotonic()
            if first is None:
                first = now if servers else None
                continue
            what, at = todo[0]
            if now - first < at:
                continue
            victims = servers if what == "forkserver" else self._alive_workers()
            if not victims:
                continue
            os.kill(self.rng.choice(victims), signal.SIGKILL)
            self.kills.append((what, round(now - self.started, 2)))
            todo.pop(0)
        while not self.done.wait(0.02):  # count the fork servers started again
            self._look()
        self.kills += [(what, None) for what, _ in todo]


def run_once(
    ranges: Path, out: Path, plan: list[tuple[str, float]], seed: int = 0, fail_fast: bool = False
) -> Try:
    """Run ``sosbox map`` with the kills of ``plan`` (empty: undisturbed)."""
    out.unlink(missing_ok=True)
    started = time.monotonic()
    proc = subprocess.Popen(
        argv(ranges, out, fail_fast),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its process group: what a hung run leaves is killed with it
    )
    killer = Killer(proc.pid, plan, seed)
    killer.start()
    status: int | None
    try:
        _, stderr = proc.communicate(timeout=GUARD)
        status = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, stderr = proc.communicate()
        status = None
    wall = time.monotonic() - started
    killer.done.set()
    killer.join()
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)  # workers orphaned by a dead fork server, if any
    beacons = json.loads(out.read_text())["beacons"] if out.exists() else None
    servers = len(killer.servers)
    return Try(killer.kills, servers, status, wall, stderr, beacons, fail_fast)


def _comparable(beacon: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in beacon.items() if k != "elapsed"}


def problems(run: Try, reference: list[dict[str, Any]]) -> list[str]:
    """What is wrong with ``run``, against the undisturbed run's beacons (empty: nothing)."""
    found = []
    if run.status is None:
        return [f"no exit within {GUARD:.0f} s"]
    if run.status not in (0, 1):
        found.append(f"exit status {run.status}")
    for line in run.stderr.splitlines():
        failed = line.startswith("sosbox: warning: beacon ") and " failed: " in line
        if not (failed or line.startswith("sosbox: hint: ")):
            found.append(f"stderr: {line}")
    if run.beacons is None:
        return [*found, "nothing written"]
    if [b["id"] for b in run.beacons] != [b["id"] for b in reference]:
        found.append("the beacons written are not those of the undisturbed run")
    for beacon, expected in zip(run.beacons, reference, strict=False):
        if beacon["status"] == "failed":
            if beacon["box"] is not None or "worker process" not in beacon["message"]:
                found.append(f"beacon {beacon['id']}: failed with a box or an unclear message")
        elif _comparable(beacon) != _comparable(expected):
            found.append(f"beacon {beacon['id']}: {beacon['status']}, differs from undisturbed")
    return found


def plan_for(rng: random.Random, window: float) -> list[tuple[str, float]]:
    """A kill of the fork server and of a worker, each at a random time within ``window``."""
    return [("forkserver", rng.uniform(0.0, window)), ("worker", rng.uniform(0.0, window))]


@dataclass
class Report:
    """The tries of one benchmark run and their problems."""

    tries: list[Try] = field(default_factory=list)
    problems: list[list[str]] = field(default_factory=list)


def bench(beacons: int, tries: int, window: float, seed: int, directory: Path) -> Report:
    """``tries`` killed runs against one undisturbed run, in ``directory``."""
    ranges = write_data(directory, beacons)
    reference = run_once(ranges, directory / "reference.json", [])
    if reference.status != 0 or reference.beacons is None:
        raise SystemExit(f"the undisturbed run failed: {reference.stderr}")
    rng = random.Random(seed)
    report = Report()
    for k in range(tries):
        run = run_once(
            ranges, directory / "killed.json", plan_for(rng, window), seed + k, k % 2 == 1
        )
        report.tries.append(run)
        report.problems.append(problems(run, reference.beacons))
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=10)
    parser.add_argument("--beacons", type=int, default=24)
    parser.add_argument("--window", type=float, default=2.5, help="seconds (default 2.5)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    if not Path("/proc/self/stat").exists():
        raise SystemExit("needs /proc (Linux)")
    print(f"sosbox map --jobs 2, {args.beacons} synthetic beacons, {args.tries} tries, ")
    print(f"kills within {args.window} s of the fork server's start; load {os.getloadavg()}")
    print(
        "| try | fail-fast | kills (s from start) | fork servers | exit | wall [s] | ok | "
        "failed | problems |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        report = bench(args.beacons, args.tries, args.window, args.seed, Path(tmp))
    for k, (run, found) in enumerate(zip(report.tries, report.problems, strict=True)):
        kills = ", ".join(f"{w} {'-' if t is None else t}" for w, t in run.kills)
        states = [b["status"] for b in run.beacons or []]
        failed = states.count("failed")
        print(
            f"| {k + 1} | {'yes' if run.fail_fast else 'no'} | {kills} | {run.servers} | "
            f"{run.status} | {run.wall:.2f} | {len(states) - failed} | {failed} | "
            f"{'; '.join(found) or 'none'} |"
        )
    walls = [run.wall for run in report.tries]
    bad = sum(bool(p) for p in report.problems)
    print(f"longest run {max(walls):.2f} s; tries with problems: {bad} of {len(walls)}")


if __name__ == "__main__":
    main()
