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


def test_plugins_verbose_lists_each_backends_options(capsys: pytest.CaptureFixture[str]) -> None:
    from sosbox.backends.batched import OPTIONS

    assert main(["plugins"]) == 0
    plain = capsys.readouterr().out
    assert main(["plugins", "-v"]) == 0
    verbose = capsys.readouterr().out
    assert "max_iter (int >= 0" not in plain
    lines = verbose.splitlines()
    start = next(k for k, line in enumerate(lines) if line.split()[:2] == ["backend", "batched"])
    listed = [line.split()[0] for line in lines[start + 2 :] if line.startswith("      ")]
    assert listed[: len(OPTIONS)] == [option.name for option in OPTIONS]
    assert any("requires: clarabel" in line for line in lines)
