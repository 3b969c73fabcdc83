"""The core command line: usage errors are one line and status 2; --version."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import sosbox
from sosbox.cli.main import main


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    script = Path(sys.executable).with_name("sosbox")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "sosbox.cli.main"]
    return subprocess.run(
        [*command, *args], capture_output=True, text=True, timeout=120, check=False
    )


def test_unknown_command_is_one_line_and_status_2() -> None:
    proc = _run("bogus")
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("sosbox: error:") and "bogus" in lines[0]
    assert "Traceback" not in proc.stderr


def test_version() -> None:
    proc = _run("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"sosbox {sosbox.__version__}"
    assert sosbox.__version__ == "0.1.0"


@pytest.mark.parametrize(
    "argv",
    [[], ["plugins", "extra"], ["--no-such-flag"]],
    ids=["no-command", "extra-argument", "unknown-flag"],
)
def test_usage_errors_in_process(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sosbox: error:")


def test_help_lists_the_core_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    assert "plugins" in capsys.readouterr().out
