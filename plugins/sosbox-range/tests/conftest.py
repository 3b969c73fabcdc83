"""Shared fixtures: synthetic data sets and a subprocess runner for ``sosbox``."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

import synthetic


@dataclass
class Run:
    returncode: int
    stdout: str
    stderr: str


def run_sosbox(*args: str | Path, cwd: Path | None = None, timeout: float = 120) -> Run:
    """Run ``python -m sosbox.cli.main ARGS`` in a subprocess."""
    proc = subprocess.run(
        [sys.executable, "-m", "sosbox.cli.main", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )
    return Run(proc.returncode, proc.stdout, proc.stderr)


@pytest.fixture
def sosbox_cli() -> Callable[..., Run]:
    return run_sosbox


BEACONS_2D = {
    "A": np.array([3.137, -2.281]),
    "B": np.array([-6.412, 4.873]),
    "C": np.array([14.29, 7.613]),
}


@pytest.fixture
def data2d(tmp_path: Path) -> tuple[Path, Path]:
    """Noise-free 2D measurements (circle trajectory, 3 beacons) and their truth file."""
    pos = synthetic.circle(36)
    r = {b: synthetic.ranges(pos, x) for b, x in BEACONS_2D.items()}
    return (
        synthetic.write_measurements(tmp_path / "ranges.csv", pos, BEACONS_2D, r),
        synthetic.write_truth(tmp_path / "beacons.csv", BEACONS_2D),
    )
