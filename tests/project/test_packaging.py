"""What the installed distributions say of themselves: version, licence, entry point."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import distribution
from pathlib import Path
from types import ModuleType

import pytest

import sosbox
import sosbox_paper
import sosbox_range

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("name", "module", "folder"),
    [
        ("sosbox", sosbox, ROOT),
        ("sosbox-range", sosbox_range, ROOT / "plugins" / "sosbox-range"),
        ("sosbox-paper", sosbox_paper, ROOT / "plugins" / "sosbox-paper"),
    ],
)
def test_version_and_licence_have_one_source(name: str, module: ModuleType, folder: Path) -> None:
    meta = distribution(name).metadata
    assert meta["Version"] == module.__version__
    assert meta["License-Expression"] == "BSD-3-Clause"
    licence = (folder / "LICENSE").read_text(encoding="utf-8")
    assert licence.startswith("BSD 3-Clause License")
    assert licence == (ROOT / "LICENSE").read_text(encoding="utf-8")


def test_python_m_sosbox_is_the_command() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "sosbox", "--version"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"sosbox {sosbox.__version__}"
    bad = subprocess.run(
        [sys.executable, "-m", "sosbox", "no-such-command"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
