"""The test plugin is registered for the test run without being installed.

Its prebuilt ``sosbox_testplugin-0.1.0.dist-info`` sits next to its package
in ``tests/fixtures/sosbox-testplugin/src``, which the test configuration puts
on ``sys.path`` and ``PYTHONPATH`` (conftest.py): the registry finds it
through the ``sosbox`` entry-point group, as an installed plugin, and
nothing is added to the environment.
"""

from __future__ import annotations

import configparser
import importlib.metadata
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from cli_run_support import run_sosbox

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "tests" / "fixtures" / "sosbox-testplugin"
SRC = FIXTURE / "src"
NAME = "sosbox-testplugin"


def _locations() -> list[Path]:
    """Where the environment's ``sosbox-testplugin`` distributions live (sys.path entries)."""
    found = importlib.metadata.distributions(name=NAME)
    return [Path(str(d.locate_file(""))).resolve() for d in found]


def test_the_distribution_found_is_the_prebuilt_dist_info() -> None:
    dist = importlib.metadata.distribution(NAME)
    assert Path(str(dist.locate_file(""))).resolve() == SRC.resolve()
    (entry,) = dist.entry_points.select(group="sosbox")
    assert entry.load().__name__ == "sosbox_testplugin.hooks"


def test_the_dist_info_says_what_the_pyproject_says() -> None:
    project = tomllib.loads((FIXTURE / "pyproject.toml").read_text())["project"]
    dist = importlib.metadata.distribution(NAME)
    assert dist.metadata["Name"] == project["name"]
    assert dist.version == project["version"]
    parser = configparser.ConfigParser()
    parser.read(SRC / "sosbox_testplugin-0.1.0.dist-info" / "entry_points.txt")
    assert dict(parser["sosbox"]) == project["entry-points"]["sosbox"]


def test_subprocesses_find_it_too() -> None:
    run = run_sosbox("plugins")
    assert run.returncode == 0, run.stderr
    rows = [line.split()[2:5] for line in run.stdout.splitlines()]
    assert ["testplugin-bilinear", "sosbox-testplugin", "0.1.0"] in rows


def test_without_the_test_configuration_the_environment_has_no_test_plugin(
    tmp_path: Path,
) -> None:
    elsewhere = [p for p in _locations() if p != SRC.resolve()]
    if elsewhere:
        pytest.skip(
            f"{NAME} is also installed in this environment ({elsewhere[0]}); the tests do not "
            f"need it: pip uninstall {NAME}"
        )
    paths = os.environ.get("PYTHONPATH", "").split(os.pathsep)
    kept = [p for p in paths if p and Path(p).resolve() != SRC.resolve()]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(kept)}
    proc = subprocess.run(
        [sys.executable, "-m", "sosbox.cli.main", "plugins"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "backend            auto" in proc.stdout
    assert "testplugin" not in proc.stdout
