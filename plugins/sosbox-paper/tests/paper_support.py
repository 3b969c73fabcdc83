"""The subprocess runner of the paper tests.

A module of its own (not conftest) so that test modules import it by a name
no other test suite uses.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path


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
