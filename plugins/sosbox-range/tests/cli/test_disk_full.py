"""``sosbox map`` on a full disk: one error line, status 2, nothing written lost or half-written.

Three ways to fill a disk: a real 64 kB tmpfs, mounted in a private user and
mount namespace (``unshare -rm``; skipped where the system allows none), so
nothing outside the test sees it; ``/dev/full`` as standard output (``-o -``
and the table; ``-o /dev/full`` itself is refused as not a regular file);
and, in-process, a write or a sync patched to raise ENOSPC.  Every output is
tried: json, jsonl (streamed), csv, geojson and the ``--plot`` PNG.  A
streamed JSON Lines file keeps the lines completed before the disk filled,
and ``--resume`` finishes it to the uninterrupted result.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import subprocess
import sys
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import synthetic
from bad_input_support import assert_refused, run_in_process, snapshot

import sosbox.cli.files
from sosbox.cli.main import main
from sosbox_range.io.measurements import plaza1
from sosbox_range.output.jsonl_stream import read_lines, read_stream

SOSBOX = str(Path(sys.executable).with_name("sosbox"))
#: Twelve beacons whose JSON Lines lines take about 2.5 kB each.
BEACONS = {f"b{k:02d}": np.array([6.0 * np.cos(k), 6.0 * np.sin(k)]) for k in range(12)}
FLAGS = ("--min-size", "0.05", "--quiet")
NO_SPACE = "No space left on device"
#: Run in the namespace: mount, SETUP, fill all but FREE bytes, run sosbox, copy what is left.
SCRIPT = """
mount -t tmpfs -o size=64k sosbox-full "$FULL" || exit 97
eval "$SETUP"
head -c 1000000 /dev/zero > "$FULL/.fill" 2>/dev/null
truncate -s "-$FREE" "$FULL/.fill"
"$@" > "$AFTER/.stdout" 2> "$AFTER/.stderr"
echo $? > "$AFTER/.status"
rm "$FULL/.fill"
cp -a "$FULL/." "$AFTER/full/"
"""


@cache
def _tmpfs_refusal() -> str | None:
    """Why no tmpfs can be mounted in a private namespace here (None: it can)."""
    if not all(shutil.which(c) for c in ("unshare", "mount", "truncate")):
        return "no unshare, mount or truncate command"
    probe = subprocess.run(
        ["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k probe /mnt"],
        capture_output=True,
        text=True,
        check=False,
    )
    return None if probe.returncode == 0 else f"unshare -rm + mount: {probe.stderr.strip()}"


def _full_disk(
    t: Path, free: int, *argv: str, setup: str = ""
) -> tuple[int, list[str], dict[str, bytes]]:
    """``sosbox ARGV`` with ``t/full`` a full 64 kB tmpfs but ``free`` bytes (page-rounded).

    ``setup`` (shell) runs first, on the empty tmpfs.  Returns the status, the
    stderr lines and every file the tmpfs holds afterwards (hidden ones too).
    """
    reason = _tmpfs_refusal()
    if reason is not None:
        pytest.skip(f"cannot mount a tmpfs in a private namespace ({reason})")
    (t / "full").mkdir()
    after = t / "after"
    (after / "full").mkdir(parents=True)
    env = {**os.environ, "FULL": str(t / "full"), "AFTER": str(after)}
    env.update(FREE=str(free), SETUP=setup)
    cmd = ["unshare", "-rm", "sh", "-c", SCRIPT, "sh", SOSBOX, *argv]
    subprocess.run(cmd, env=env, check=True, timeout=600)
    stderr = (after / ".stderr").read_text()
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    left = {p.name: p.read_bytes() for p in (after / "full").rglob("*") if p.is_file()}
    return int((after / ".status").read_text()), stderr.splitlines(), left


def _twelve_beacons(t: Path) -> Path:
    pos = synthetic.circle(24)
    r = {b: synthetic.ranges(pos, x) for b, x in BEACONS.items()}
    return synthetic.write_measurements(t / "ranges.csv", pos, BEACONS, r)


def _timeless(data: bytes) -> bytes:
    return re.sub(rb'"elapsed": [-+.e0-9]+', b'"elapsed": 0', data)


def _whole_lines(data: bytes) -> list[dict[str, Any]]:
    """The lines of ``data``, each a whole beacon object with its fingerprint."""
    assert data.endswith(b"\n")
    lines = [json.loads(x) for x in data.splitlines()]
    assert all(isinstance(b["fingerprint"], dict) for b in lines)
    return lines


def test_a_streamed_jsonl_file_keeps_its_complete_lines_and_resumes(tmp_path: Path) -> None:
    ranges = _twelve_beacons(tmp_path)
    full = tmp_path / "uninterrupted.jsonl"
    assert main(["map", str(ranges), *FLAGS, "-o", str(full)]) == 0
    out = str(tmp_path / "full" / "r.jsonl")
    status, lines, left = _full_disk(tmp_path, 8192, "map", str(ranges), *FLAGS, "-o", out)
    assert_refused(status, lines, f"{out}: cannot write ({NO_SPACE}); its complete lines")
    assert set(left) == {"r.jsonl"}  # no temporary file left
    kept = left["r.jsonl"]
    assert 0 < len(_whole_lines(kept)) < len(BEACONS)
    assert _timeless(full.read_bytes()).startswith(_timeless(kept))  # the first beacons' lines
    resumed = tmp_path / "r.jsonl"
    resumed.write_bytes(kept)
    assert main(["map", str(ranges), *FLAGS, "-o", str(resumed), "--resume"]) == 0
    assert resumed.read_bytes().startswith(kept)
    assert _timeless(resumed.read_bytes()) == _timeless(full.read_bytes())


def test_the_issue_run_with_leaves_on_8_kb(tmp_path: Path) -> None:
    """Plaza1 with --leaves (lines of tens of kB) to a tmpfs with 8 kB free."""
    data = plaza1()
    out = str(tmp_path / "full" / "r.jsonl")
    argv = (
        "map",
        str(data.ranges),
        "--model",
        "range",
        "--error-bound",
        "4",
        "--outliers",
        "0.2",
        "--leaves",
    )
    status, lines, left = _full_disk(tmp_path, 8192, *argv, "--min-size", "0.02", "-o", out)
    assert_refused(status, lines, f"{out}: cannot write ({NO_SPACE})")
    assert left == {}  # the file this run created, without a complete line, is removed


def test_a_resumed_file_on_a_full_disk_keeps_its_lines(tmp_path: Path) -> None:
    """The disk fills while a resumed run appends: the resumed lines stay as they were."""
    ranges = _twelve_beacons(tmp_path)
    first = tmp_path / "first.jsonl"
    assert main(["map", str(ranges), *FLAGS, "--beacon", "b00", "-o", str(first)]) == 0
    out = str(tmp_path / "full" / "r.jsonl")
    argv = ("map", str(ranges), *FLAGS, "-o", out, "--resume")
    status, lines, left = _full_disk(tmp_path, 4096, *argv, setup=f'cp "{first}" "$FULL/r.jsonl"')
    assert_refused(status, lines, "its complete lines are kept: make room and run again with")
    assert set(left) == {"r.jsonl"}
    assert left["r.jsonl"].startswith(first.read_bytes()) and len(_whole_lines(left["r.jsonl"])) > 1


@pytest.mark.parametrize("fmt", ["json", "csv", "geojson", "png"])
def test_a_whole_file_output_on_a_full_disk_keeps_the_old_file(fmt: str, tmp_path: Path) -> None:
    """json, csv, geojson and the figure: the old target survives, no temporary is left."""
    ranges = _twelve_beacons(tmp_path)
    target = str(tmp_path / "full" / f"r.{fmt}")
    argv = ["map", str(ranges), *FLAGS, "--plot" if fmt == "png" else "-o", target]
    if fmt == "png":
        argv += ["-o", str(tmp_path / "r.json")]  # on a disk with room, but written with the plot
    status, lines, left = _full_disk(tmp_path, 0, *argv, setup=f'printf old > "{target}"')
    assert_refused(status, lines, f"{target}: cannot write ({NO_SPACE})")
    assert left == {f"r.{fmt}": b"old"}
    assert not (tmp_path / "r.json").exists()


@pytest.mark.parametrize("fmt", ["json", "jsonl", "csv", "geojson"])
def test_standard_output_on_dev_full_is_one_line(fmt: str, tmp_path: Path) -> None:
    ranges = _twelve_beacons(tmp_path)
    argv = [SOSBOX, "map", str(ranges), *FLAGS, "--beacon", "b00", "-o", "-", "--format", fmt]
    with open("/dev/full", "wb") as devfull:
        proc = subprocess.run(argv, stdout=devfull, stderr=subprocess.PIPE, text=True, timeout=120)
    expected = f"-o -: cannot write to standard output ({NO_SPACE})"
    assert_refused(proc.returncode, proc.stderr.splitlines(), expected)


def test_the_table_on_dev_full_is_one_line(tmp_path: Path) -> None:
    ranges = _twelve_beacons(tmp_path)
    argv = [SOSBOX, "map", str(ranges), "--min-size", "0.05", "--beacon", "b00"]
    with open("/dev/full", "wb") as devfull:
        proc = subprocess.run(argv, stdout=devfull, stderr=subprocess.PIPE, text=True, timeout=120)
    expected = f"cannot write the table to standard output ({NO_SPACE})"
    assert_refused(proc.returncode, proc.stderr.splitlines(), expected)


def _enospc() -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_line_cut_by_enospc_is_taken_back(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """In-process: the 4th line is half written, then ENOSPC; the file keeps 3 whole lines."""
    ranges = _twelve_beacons(tmp_path)
    real_write, lines_seen = os.write, []

    def write(fd: int, data: bytes | memoryview) -> int:
        if bytes(data[:7]) == b'{"id": ':
            lines_seen.append(fd)
            if len(lines_seen) == 4:
                real_write(fd, data[: len(data) // 2])
                raise _enospc()
        return real_write(fd, data)

    out = tmp_path / "r.jsonl"
    before = snapshot(tmp_path)
    monkeypatch.setattr(os, "write", write)
    status, lines = run_in_process("map", [str(ranges), *FLAGS, "-o", str(out)], capsys)
    monkeypatch.undo()
    assert_refused(status, lines, f"{out}: cannot write ({NO_SPACE}); its complete lines")
    assert sorted(set(snapshot(tmp_path)) - set(before)) == ["r.jsonl"]
    assert [b["id"] for b in _whole_lines(out.read_bytes())] == list(BEACONS)[:3]
    assert not read_stream(out).truncated


class _NoRoomOs:
    """The ``os`` module as the atomic writer sees it on a full disk: every sync fails."""

    def __getattr__(self, name: str) -> Any:
        return getattr(os, name)

    @staticmethod
    def fsync(fd: int) -> None:
        raise _enospc()


@pytest.mark.parametrize("fmt", ["json", "jsonl", "csv", "geojson", "png"])
def test_enospc_at_the_final_sync_keeps_the_old_file(
    fmt: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """In-process: every whole-file write fails at its sync; old files stay, no temporary left.

    A streamed JSON Lines file keeps every line (in completion order) for --resume.
    """
    ranges = _twelve_beacons(tmp_path)
    target = tmp_path / f"r.{fmt}"
    target.write_bytes(b"old\n")
    flag = "--plot" if fmt == "png" else "-o"
    argv = [str(ranges), *FLAGS, "--beacon", "b00", "--beacon", "b01", flag, str(target)]
    monkeypatch.setattr(sosbox.cli.files, "os", _NoRoomOs())
    status, lines = run_in_process("map", argv, capsys)
    monkeypatch.undo()
    assert_refused(status, lines, f"{target}: cannot write ({NO_SPACE})")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r." + fmt, "ranges.csv"]
    if fmt != "jsonl":
        assert target.read_bytes() == b"old\n"
        return
    assert "keeps every beacon streamed (in completion order)" in lines[0]
    assert [b["id"] for b in _whole_lines(target.read_bytes())] == ["b00", "b01"]
    assert main(["map", *argv, "--resume"]) == 0
    assert [b["id"] for b in read_lines(target)] == ["b00", "b01"]
