"""A short synthetic ``sosbox locate`` run for the output tests: files, arguments, runner.

A 12 s walk of a robot (never faster than 1 m/s) among the four beacons of
:mod:`locate_sets`, an exact range every 0.2 s except in a gap of 2 s (the
epoch at 6 s has fewer than three ranges in its ±0.5 s window), epochs every
2 s: seven epochs of well under 0.1 s each.  The true path stops at 10.5 s,
so the last epoch (12 s) has no truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from locate_sets import BEACONS, range_log, walk

from sosbox.cli.main import main

#: The gap without ranges (s) and where the true path ends.
GAP = (5.3, 6.7)
TRUTH_END = 10.5

#: The flags of every run (the motion bound, the band, the epochs).
FLAGS = ("--speed", "1.1", "--error-bound", "0.2", "--window", "0.5", "--every", "2")


@dataclass(frozen=True)
class Files:
    """The input files of the run."""

    ranges: Path
    beacons: Path
    truth: Path

    def argv(self, out: Path | str, *extra: str, truth: bool = True) -> list[str]:
        """``sosbox locate`` arguments writing ``out``."""
        args = ["locate", str(self.ranges), "--beacons", str(self.beacons), *FLAGS]
        if truth:
            args += ["--truth", str(self.truth)]
        return [*args, "-o", str(out), "--quiet", *extra]


def write_files(directory: Path, seed: int = 5) -> Files:
    """Write the ranges (CSV ``t,beacon_id,range``), beacons and true path into ``directory``."""
    rng = np.random.default_rng(seed)
    times, positions = walk(rng, 25, 0.5, speed=1.0, start=(-3.0, 2.0))
    t, ids, r = range_log(rng, times, positions, 0.2)
    keep = (t < GAP[0]) | (t > GAP[1])
    rows = [
        f"{float(a)!r},{b},{float(c)!r}" for a, b, c, k in zip(t, ids, r, keep, strict=True) if k
    ]
    ranges = directory / "ranges.csv"
    ranges.write_text("t,beacon_id,range\n" + "\n".join(rows) + "\n")
    beacons = directory / "beacons.csv"
    beacons.write_text(
        "beacon_id,x,y\n" + "".join(f"{b},{x!r},{y!r}\n" for b, (x, y) in BEACONS.items())
    )
    truth = directory / "truth.csv"
    inside = times <= TRUTH_END
    truth.write_text(
        "t,x,y\n"
        + "".join(
            f"{float(a)!r},{float(x)!r},{float(y)!r}\n"
            for a, (x, y) in zip(times[inside], positions[inside], strict=True)
        )
    )
    return Files(ranges, beacons, truth)


def run(argv: list[str], capsys: pytest.CaptureFixture[str] | None = None, status: int = 0) -> Any:
    """Run ``sosbox`` in process, assert its exit status; the captured output if ``capsys``."""
    assert main(argv) == status
    return None if capsys is None else capsys.readouterr()


def without_cpu(value: Any) -> Any:
    """``value`` without its CPU times (``cpu``, ``timing``): what two runs share."""
    if isinstance(value, dict):
        return {k: without_cpu(v) for k, v in value.items() if k not in ("cpu", "timing")}
    if isinstance(value, list):
        return [without_cpu(v) for v in value]
    return value
