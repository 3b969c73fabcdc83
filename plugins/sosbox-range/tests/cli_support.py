"""The subprocess runner and data shared by the range plugin's tests.

A module of its own (not conftest) so that test modules import it by a name
no other test suite uses.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np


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


BEACONS_2D = {
    "A": np.array([3.137, -2.281]),
    "B": np.array([-6.412, 4.873]),
    "C": np.array([14.29, 7.613]),
}
