"""Shared fixtures of the paper tests: a subprocess runner for ``sosbox``."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from paper_support import Run, run_sosbox


@pytest.fixture
def sosbox_cli() -> Callable[..., Run]:
    return run_sosbox
