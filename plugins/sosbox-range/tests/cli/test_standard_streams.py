"""``sosbox map`` with a closed or vanishing standard output.

A closed standard output (``>&-``) with ``-o -`` is refused before the search
(exit 2, one line); with ``-o FILE`` the run writes its file as usual, and that
file does not receive what was meant for descriptor 1.  A reader that leaves
early (``| head -c 10``) ends the run with one line and exit 2, no traceback.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

SOSBOX = str(Path(sys.executable).with_name("sosbox"))
#: The exact range model: 120 beacons map in seconds (the data-chosen defaults take longer).
EXACT = ("--model", "range", "--error-bound", "0")
ROBOTS = [(0.0, 0.0), (3.0, 1.0), (1.0, 4.0), (-2.0, 2.0), (4.0, 4.0), (2.0, -3.0)]


def _ranges(path: Path, beacons: int) -> Path:
    rows = ["beacon_id,robot_x,robot_y,range"]
    for k in range(beacons):
        beacon = (1.0 + 0.1 * k, 1.0 - 0.05 * k)
        rows += [f"b{k},{x},{y},{math.dist((x, y), beacon)!r}" for x, y in ROBOTS]
    path.write_text("\n".join(rows) + "\n")
    return path


def _closed_stdout(argv: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """``sosbox ARGV`` started with descriptor 1 closed."""
    return subprocess.run(
        ["sh", "-c", 'exec "$@" >&-', "sh", SOSBOX, *argv],
        cwd=cwd,
        capture_output=False,
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.mark.parametrize("fmt", ["json", "jsonl", "csv", "geojson"])
def test_closed_stdout_with_dash_output_is_refused_before_the_search(
    fmt: str, tmp_path: Path
) -> None:
    ranges = _ranges(tmp_path / "ranges.csv", 1)
    before = sorted(p.name for p in tmp_path.iterdir())
    proc = _closed_stdout(["map", str(ranges), "-o", "-", "--format", fmt, "--quiet"], tmp_path)
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2
    assert len(lines) == 1 and lines[0].startswith("sosbox: error: -o -: standard output is closed")
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_closed_stdout_still_writes_the_output_file_intact(jobs: str, tmp_path: Path) -> None:
    ranges = _ranges(tmp_path / "ranges.csv", 3)
    out = tmp_path / "out.json"
    proc = _closed_stdout(["map", str(ranges), "-o", str(out), "--jobs", jobs], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    result = json.loads(out.read_text())  # nothing else was written into the file
    assert [b["id"] for b in result["beacons"]] == ["b0", "b1", "b2"]
    assert all(b["status"] == "ok" for b in result["beacons"])


@pytest.mark.parametrize("fmt", ["json", "jsonl"])
def test_a_reader_that_leaves_early_gets_one_line_and_exit_2(fmt: str, tmp_path: Path) -> None:
    ranges = _ranges(tmp_path / "ranges.csv", 120)
    argv = [SOSBOX, "map", str(ranges), *EXACT, "-o", "-", "--format", fmt, "--leaves", "--quiet"]
    with subprocess.Popen(
        argv, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    ) as proc:
        assert proc.stdout is not None and proc.stderr is not None
        assert proc.stdout.read(10)
        proc.stdout.close()
        stderr = proc.stderr.read()
        status = proc.wait(timeout=120)
    assert status == 2, stderr
    assert stderr.splitlines() == [
        "sosbox: error: -o -: cannot write to standard output (Broken pipe)"
    ]


def test_the_full_output_is_larger_than_a_pipe_buffer(tmp_path: Path) -> None:
    """The early-reader test is real: its output cannot fit in the pipe at once."""
    ranges = _ranges(tmp_path / "ranges.csv", 120)
    proc = subprocess.run(
        [SOSBOX, "map", str(ranges), *EXACT, "-o", "-", "--leaves", "--quiet"],
        capture_output=True,
        timeout=120,
        check=True,
    )
    assert len(proc.stdout) > 4 * (os.sysconf("SC_PAGE_SIZE") * 16)


@pytest.mark.parametrize("argv", [["plugins"], ["--version"]])
def test_a_full_standard_output_is_one_line_and_exit_2(argv: list[str]) -> None:
    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [SOSBOX, *argv], stdout=full, stderr=subprocess.PIPE, text=True, timeout=120
        )
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        "sosbox: error: cannot write to standard output (No space left on device)"
    ]
