"""A subprocess runner of ``sosbox`` shared by the plugins' test suites.

Importable from every test suite of the repository (``pythonpath`` in the
root ``pyproject.toml``).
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
