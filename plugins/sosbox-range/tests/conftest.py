"""Shared fixtures: synthetic data sets and a subprocess runner for ``sosbox``."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "support"))

import synthetic
from cli_support import BEACONS_2D, Run, run_sosbox


@pytest.fixture
def sosbox_cli() -> Callable[..., Run]:
    return run_sosbox


@pytest.fixture
def data2d(tmp_path: Path) -> tuple[Path, Path]:
    """Noise-free 2D measurements (circle trajectory, 3 beacons) and their truth file."""
    pos = synthetic.circle(36)
    r = {b: synthetic.ranges(pos, x) for b, x in BEACONS_2D.items()}
    return (
        synthetic.write_measurements(tmp_path / "ranges.csv", pos, BEACONS_2D, r),
        synthetic.write_truth(tmp_path / "beacons.csv", BEACONS_2D),
    )
