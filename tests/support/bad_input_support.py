"""Helpers of the bad-input suites of ``sosbox search`` and ``sosbox map``.

A case writes its inputs into a workspace, runs the command in-process or as a
real ``sosbox`` process, and expects status 2, one ``sosbox: error:`` line on
stderr and the workspace unchanged (:func:`snapshot`).  Importable from every
test suite of the repository (``pythonpath`` in the root ``pyproject.toml``).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import sys
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from sosbox.cli.main import main

ERROR_LINE = re.compile(r"^sosbox( \w+)?: error: ")
#: Path under the workspace -> ``(kind, content)``.
State = dict[str, tuple[str, object]]
#: The command-line arguments of a case, given the workspace.
Argv = Callable[[Path], list[str]]
#: Case name -> its arguments and a part of the one error line expected.
Cases = dict[str, tuple[Argv, str]]


def csv_format_cases(csv: Callable[[str | bytes], Argv], head: str) -> Cases:
    """Input CSV files that both commands refuse alike; ``csv(content)`` passes one."""
    return {
        "empty file": (csv(""), "the file is empty"),
        "binary file": (csv(bytes(range(256)) * 4), "not a text (UTF-8) CSV file"),
        "header only": (csv(head), "no measurements (only a header row)"),
    }


def search_flag_cases(flags: Callable[..., Argv]) -> Cases:
    """Bad values of the shared search flags; ``flags(*extra)`` adds ``extra``."""
    return {
        "min-size negative": (flags("--min-size", "-1"), "--min-size: min_size must be > 0"),
        "outliers 1": (flags("--outliers", "1"), "--outliers: outlier_fraction must be in [0, 1)"),
        "max-boxes 0": (flags("--max-boxes", "0"), "--max-boxes: max_boxes must be a positive"),
        "time-budget -1": (flags("--time-budget", "-1"), "--time-budget: time_budget must be > 0"),
        "unknown flag": (flags("--frobnicate"), "unrecognized arguments: --frobnicate"),
    }


def config_cases(toml: Callable[[str | bytes], Argv]) -> Cases:
    """Bad ``--config`` files; ``toml(content)`` passes one."""
    return {
        "config: TOML syntax error": (toml("min_size = \n"), "invalid TOML"),
        "config: binary file": (toml(b"\xff\xfe\x00\x01garbage"), "bad.toml: "),
        "config: unknown key": (toml("frobnicate = 1\n"), "unknown setting 'frobnicate'"),
    }


def write_file(root: Path, name: str, content: str | bytes) -> str:
    """Write ``content`` (UTF-8 if text) to ``root / name``; return the path."""
    path = root / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return str(path)


def make_fifo(t: Path) -> str:
    """A named pipe ``pipe.json`` in ``t``."""
    os.mkfifo(t / "pipe.json")
    return str(t / "pipe.json")


def skip_unsupported(case: str) -> None:
    """Skip a FIFO or ``/proc`` case where the system has none."""
    if "FIFO" in case and not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    if "/proc" in case and not Path("/proc/self").is_dir():
        pytest.skip("no /proc file system")


def snapshot(root: Path) -> State:
    """Every entry under ``root`` (hidden ones too): files by content, links by target."""
    state: State = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in sorted(dirnames + filenames):
            p = Path(dirpath, name)
            key = str(p.relative_to(root))
            if p.is_symlink():
                state[key] = ("link", os.readlink(p))
            elif p.is_dir():
                state[key] = ("dir", None)
            elif p.is_file():
                state[key] = ("file", p.read_bytes())
            else:
                state[key] = ("other", p.stat().st_mode)
    return state


def run_in_process(
    command: str, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> tuple[int, list[str]]:
    """``sosbox COMMAND ARGV``: the status and the stderr lines (warnings counted as lines)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            status = main([command, *argv])
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else 1
    lines = capsys.readouterr().err.splitlines()
    return status, lines + [f"{w.category.__name__}: {w.message}" for w in caught]


def run_subprocess(
    command: str, argv: list[str], prefix: tuple[str, ...] = ()
) -> tuple[int, list[str]]:
    """``sosbox COMMAND ARGV`` as a real process (``prefix``: e.g. a privilege dropper)."""
    script = Path(sys.executable).with_name("sosbox")
    proc = subprocess.run(
        [*prefix, str(script), command, *argv],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert "Traceback" not in proc.stderr
    return proc.returncode, proc.stderr.splitlines()


def assert_refused(status: int, lines: list[str], expected: str) -> None:
    """Status 2 and exactly one ``sosbox: error:`` line containing ``expected``."""
    assert status == 2, lines
    assert len(lines) == 1, lines
    assert ERROR_LINE.match(lines[0]), lines[0]
    assert expected in lines[0], lines[0]


def assert_refused_in_process(
    command: str, argv: list[str], t: Path, expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """``sosbox COMMAND ARGV`` in-process is refused and leaves the workspace ``t`` as it was."""
    before = snapshot(t)
    assert_refused(*run_in_process(command, argv, capsys), expected)
    assert snapshot(t) == before


def assert_refused_in_subprocess(
    command: str, argv: list[str], t: Path, expected: str, prefix: tuple[str, ...] = ()
) -> str:
    """As :func:`assert_refused_in_process`, as a real process; the error line."""
    before = snapshot(t)
    status, lines = run_subprocess(command, argv, prefix)
    assert_refused(status, lines, expected)
    assert snapshot(t) == before
    return lines[0]


@contextlib.contextmanager
def read_only_directory(path: Path) -> Iterator[Path]:
    """A new directory ``path`` without write permission, made writable again at the end."""
    path.mkdir()
    path.chmod(0o555)
    try:
        yield path
    finally:
        path.chmod(0o755)


def unprivileged() -> tuple[str, ...]:
    """A command prefix under which permission bits bind (root keeps CAP_DAC_OVERRIDE)."""
    if os.geteuid() != 0:
        return ()
    if shutil.which("setpriv") is None:
        pytest.skip("running as root without setpriv: a read-only directory is writable")
    caps = "-dac_override,-dac_read_search"
    return ("setpriv", f"--inh-caps={caps}", f"--bounding-set={caps}", "--")
