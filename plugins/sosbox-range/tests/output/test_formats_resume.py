"""``--format jsonl``: beacons streamed as they finish, and ``--resume`` after a killed run."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from bad_input_support import assert_refused_in_process
from cli_support import BEACONS_2D, Run, run_sosbox

from sosbox_range.io.measurements import load_measurements, plaza1
from sosbox_range.mapping.batch import map_beacons
from sosbox_range.output.document import beacon_to_dict, write_together
from sosbox_range.output.jsonl_stream import read_lines, read_stream
from sosbox_range.output.plan import OutputPlan

Cli = Callable[..., Run]
#: Plaza1 settings under which each beacon takes a good fraction of a second.
PLAZA = (
    "--model",
    "range",
    "--error-bound",
    "4",
    "--outliers",
    "0.2",
    "--min-size",
    "0.02",
    "--quiet",
)


def _untimed(beacons: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The beacon objects without ``elapsed`` and a JSON Lines line's ``fingerprint``."""
    for b in beacons:
        b.pop("elapsed")
        b.pop("fingerprint", None)
    return beacons


def _lines(path: Path) -> list[dict[str, Any]]:
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert all("fingerprint" in b for b in lines)
    return _untimed(lines)


@pytest.fixture(scope="module")
def plaza_serial(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    """The beacons of an uninterrupted serial JSON run on Plaza1 (timings removed)."""

    out = tmp_path_factory.mktemp("serial") / "serial.json"
    run = run_sosbox("map", plaza1().ranges, *PLAZA, "-o", out)
    assert run.returncode == 0, run.stderr
    return _untimed(json.loads(out.read_text())["beacons"])


def test_jsonl_lines_are_the_json_beacons_in_beacon_order(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, truth = data2d
    js, jl = tmp_path / "r.json", tmp_path / "r.jsonl"
    common = ("--truth", truth, "--min-size", "0.01", "--quiet")
    assert sosbox_cli("map", ranges, *common, "-o", js).returncode == 0
    run = sosbox_cli("map", ranges, *common, "-o", jl, "--jobs", "2")
    assert run.returncode == 0, run.stderr
    assert [b["id"] for b in _lines(jl)] == list(BEACONS_2D)
    assert _lines(jl) == _untimed(json.loads(js.read_text())["beacons"])
    assert jl.read_bytes().endswith(b"}\n") and b"\n\n" not in jl.read_bytes()


def _kill_after_lines(args: list[str], out: Path, lines: int) -> int:
    """Start ``sosbox map``, SIGKILL it once ``out`` holds ``lines`` complete lines.

    Returns the number of complete lines the killed run left.
    """
    cmd = [sys.executable, "-m", "sosbox.cli.main", "map", *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and out.read_bytes().count(b"\n") >= lines:
                os.kill(proc.pid, signal.SIGKILL)
                break
            time.sleep(0.005)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    return out.read_bytes().count(b"\n")


def test_resume_after_sigkill_finishes_with_the_serial_beacons(
    plaza_serial: list[dict[str, Any]], sosbox_cli: Cli, tmp_path: Path
) -> None:
    out = tmp_path / "run.jsonl"
    args = [str(plaza1().ranges), *PLAZA, "-o", str(out)]
    left = _kill_after_lines(args, out, 2)
    assert 2 <= left < len(plaza_serial)  # streamed: lines were on disk before the end
    kept = read_lines(out)
    assert [b["id"] for b in kept] == [b["id"] for b in plaza_serial[:left]]  # serial order
    run = sosbox_cli("map", *args, "--resume")
    assert run.returncode == 0, run.stderr
    assert _lines(out) == plaza_serial
    assert _untimed(kept) == plaza_serial[:left]  # the resumed beacons were not mapped again


def test_resume_drops_a_truncated_last_line(
    plaza_serial: list[dict[str, Any]], sosbox_cli: Cli, tmp_path: Path
) -> None:
    full = tmp_path / "full.jsonl"
    assert sosbox_cli("map", plaza1().ranges, *PLAZA, "-o", full).returncode == 0
    lines = full.read_bytes().splitlines(keepends=True)
    out = tmp_path / "cut.jsonl"
    out.write_bytes(lines[0] + lines[1][: len(lines[1]) // 2])  # killed while writing line 2
    state = read_stream(out)
    assert state.truncated and list(state.beacons) == [plaza_serial[0]["id"]]
    run = sosbox_cli("map", plaza1().ranges, *PLAZA, "-o", out, "--resume")
    assert run.returncode == 0, run.stderr
    assert _lines(out) == plaza_serial
    assert out.read_bytes().startswith(lines[0])  # the kept line is kept byte for byte


def test_resume_without_a_file_maps_everything_and_with_all_beacons_maps_nothing(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, _ = data2d
    out = tmp_path / "new.jsonl"
    run = sosbox_cli("map", ranges, "--min-size", "0.01", "-o", out, "--resume", "--quiet")
    assert run.returncode == 0, run.stderr
    first = out.read_bytes()
    assert [b["id"] for b in read_lines(out)] == list(BEACONS_2D)
    run = sosbox_cli("map", ranges, "--min-size", "0.01", "-o", out, "--resume")
    assert run.returncode == 0, run.stderr
    assert out.read_bytes() == first  # nothing mapped again (same elapsed values)
    assert "3 beacons resumed from" in run.stdout


def _good_line(ranges: Path, tmp_path: Path) -> bytes:
    """The line of beacon A, as ``sosbox map -o FILE.jsonl`` writes it (default settings)."""
    out = tmp_path / "a.jsonl"
    assert run_sosbox("map", ranges, "--beacon", "A", "-o", out, "--quiet").returncode == 0
    return out.read_bytes()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (lambda a: a + b"not json\n", "line 2: not a beacon line"),
        (lambda a: a + a, "line 2: beacon 'A' appears twice"),
        (lambda a: a.replace(b'"id": "A"', b'"id": "Z"'), "holds beacon 'Z', which this run"),
        (lambda a: b"[1, 2]\n", "line 1: not a beacon line of `sosbox map --format jsonl` (no"),
        (lambda a: b'{"id": "A"}\n', "has no fingerprint (written by an older sosbox-range, or"),
    ],
    ids=["not json", "twice", "foreign", "not an object", "no fingerprint"],
)
def test_resume_refuses_a_file_of_another_kind_and_leaves_it_alone(
    data2d: tuple[Path, Path],
    tmp_path: Path,
    content: Callable[[bytes], bytes],
    message: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    ranges, _ = data2d
    out = tmp_path / "r.jsonl"
    out.write_bytes(content(_good_line(ranges, tmp_path)))
    assert_refused_in_process(
        "map", [str(ranges), "-o", str(out), "--resume"], tmp_path, message, capsys
    )


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["-o", "r.json", "--resume"], "--resume continues a JSON Lines file"),
        (["--resume"], "no -o given"),
        (["-o", "-", "--format", "jsonl", "--resume"], "-o - (jsonl) given"),
        (["-o", "r.jsonl", "--resume", "--plot", "f.png"], "--resume draws no figure"),
    ],
)
def test_resume_needs_a_jsonl_file(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path, flags: list[str], message: str
) -> None:
    ranges, _ = data2d
    run = sosbox_cli("map", ranges, *flags, cwd=tmp_path)
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and message in run.stderr, run.stderr
    assert {p.name for p in tmp_path.iterdir()} == {"ranges.csv", "beacons.csv"}  # nothing written


def test_a_refused_run_leaves_an_existing_jsonl_file_alone(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, _ = data2d
    out = tmp_path / "old.jsonl"
    out.write_bytes(b'{"id": "old"}\n')
    run = sosbox_cli("map", ranges, "-o", out, "--beacon", "nope")
    assert run.returncode == 2
    assert out.read_bytes() == b'{"id": "old"}\n'


def test_jsonl_to_standard_output_streams_one_line_per_beacon(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, _ = data2d
    js = tmp_path / "r.json"
    assert sosbox_cli("map", ranges, "--min-size", "0.01", "-o", js, "--quiet").returncode == 0
    run = sosbox_cli("map", ranges, "--min-size", "0.01", "-o", "-", "--format", "jsonl")
    assert run.returncode == 0, run.stderr
    beacons = _untimed([json.loads(line) for line in run.stdout.splitlines()])
    assert beacons == _untimed(json.loads(js.read_text())["beacons"])
    assert "3 beacons, searched in" in run.stderr  # the table goes to stderr


def test_lines_stream_in_completion_order_and_end_in_beacon_order(
    data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, _ = data2d
    result = map_beacons(load_measurements(ranges), min_size=0.01)
    out = tmp_path / "r.jsonl"
    args = argparse.Namespace(
        output=str(out), format=None, crs=None, leaves=False, resume=False, plot=None
    )
    plan = OutputPlan.from_args(args)
    assert plan.fmt == "jsonl" and not out.exists()
    for k, b in enumerate(reversed(result.beacons), start=1):  # as if the last finished first
        plan.on_result(b)
        assert [x["id"] for x in read_lines(out)] == [x.id for x in result.beacons][::-1][:k]
    plan.close()
    write_together(plan.files(result, {}, [b.id for b in result.beacons]))
    assert read_lines(out) == [beacon_to_dict(b) for b in result.beacons]
