"""``sosbox map`` progress: per-level reports, ``-q``/``-v``, the bar on a terminal, ``--jobs``."""

from __future__ import annotations

import io
import json
import re
from collections import Counter
from pathlib import Path

import pytest
from cli_support import BEACONS_2D

from sosbox.cli.main import main
from sosbox.plugin_api import LevelReport
from sosbox_range.io.measurements import load_measurements
from sosbox_range.mapping.batch import map_beacons

SGR = re.compile(r"\x1b\[[0-9;]*m")
LEVEL_LINE = re.compile(r"^sosbox: beacon (\w+): level (\d+): (\d+) alive, ")
BEACON_LINE = re.compile(r"^sosbox: beacon (\w+): (ok|empty|dead_end|unfinished|failed)\b")


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def _map(data: Path, out: Path, *flags: str) -> int:
    return main(["map", str(data), "--min-size", "0.01", "-o", str(out), *flags])


def test_map_beacons_reports_every_level_of_every_beacon(data2d: tuple[Path, Path]) -> None:
    seen: list[tuple[str, LevelReport]] = []
    result = map_beacons(
        load_measurements(data2d[0]),
        min_size=0.01,
        on_level=lambda beacon, report: seen.append((beacon, report)),
    )
    for b in result.beacons:
        mine = [r for beacon, r in seen if beacon == b.id]
        assert [r.level for r in mine] == list(range(1, b.stats["levels"] + 1))
        assert mine[-1].alive == 0 and mine[-1].boxes == b.stats["boxes_evaluated"]
    # In beacon order: a beacon's levels end before the next one's start.
    assert [beacon for beacon, _ in seen] == sorted(
        (beacon for beacon, _ in seen), key=list(BEACONS_2D).index
    )


def test_auto_outliers_reports_the_levels_of_every_pass(data2d: tuple[Path, Path]) -> None:
    seen: list[LevelReport] = []
    result = map_beacons(
        load_measurements(data2d[0]),
        beacons=["A"],
        min_size=0.05,
        auto_outliers=4.0,
        on_level=lambda _, report: seen.append(report),
    )
    (beacon,) = result.beacons
    passes = [r.level for r in seen].count(1)
    assert passes >= 2  # the first pass, then the tuned search
    assert seen[-1].level == beacon.stats["levels"]  # the last pass is the reported result


def test_verbose_logs_each_level_and_each_beacon(
    data2d: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.json"
    assert _map(data2d[0], out, "--model", "range", "--error-bound", "0", "-v") == 0  # one pass
    doc = json.loads(out.read_text())
    lines = capsys.readouterr().err.splitlines()
    levels = Counter(m[1] for m in map(LEVEL_LINE.match, lines) if m)
    beacons = [m[1] for m in map(BEACON_LINE.match, lines) if m]
    assert beacons == list(BEACONS_2D)
    assert levels == {b["id"]: b["stats"]["levels"] for b in doc["beacons"]}
    assert len(lines) == sum(levels.values()) + len(beacons)  # nothing else at -v


def test_quiet_prints_nothing_on_a_successful_run(
    data2d: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.json"
    assert _map(data2d[0], out, "-q") == 0
    assert capsys.readouterr() == ("", "")
    assert [b["status"] for b in json.loads(out.read_text())["beacons"]] == ["ok"] * 3


def test_default_off_a_terminal_prints_only_the_table(
    data2d: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _map(data2d[0], tmp_path / "r.json") == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "beacon" in captured.out


def test_jobs_keep_the_beacon_lines_but_not_the_levels(
    data2d: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("NO_COLOR", "1")
    terminal = Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    assert _map(data2d[0], tmp_path / "r.json", "--jobs", "2", "-v") == 0
    text = terminal.getvalue()
    # Log lines end in a newline; the bar is redrawn after each, behind a carriage return.
    lines = [line.rpartition("\r")[2] for line in text.split("\n")]
    assert sorted(m[1] for m in map(BEACON_LINE.match, lines) if m) == sorted(BEACONS_2D)
    assert not any(map(LEVEL_LINE.match, lines))  # the workers' searches do not report
    assert " level " not in text and re.search(r"beacon [ABC] done", text)  # nor in the bar


@pytest.mark.parametrize("no_color", [None, "1"])
def test_a_terminal_shows_the_bar_with_the_running_search(
    data2d: tuple[Path, Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    no_color: str | None,
) -> None:
    monkeypatch.delenv("NO_COLOR", raising=False)
    if no_color is not None:
        monkeypatch.setenv("NO_COLOR", no_color)
    terminal = Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    assert _map(data2d[0], tmp_path / "r.json") == 0
    text = terminal.getvalue()
    assert "mapping:" in text and "/3 [" in text  # a bar of 3 beacons
    assert re.search(r"beacon C level \d+ alive 0 tests \d+", text)
    assert (SGR.search(text) is None) == (no_color is not None)


def test_quiet_and_verbose_together_is_a_usage_error(
    data2d: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        _map(data2d[0], tmp_path / "r.json", "--quiet", "-vv")
    assert info.value.code == 2 and len(capsys.readouterr().err.splitlines()) == 1
    assert not (tmp_path / "r.json").exists()
