"""Progress and logging on the command line: ``-q``/``-v``, the status bar, ``NO_COLOR``.

The search runs through :func:`sosbox.cli.main.main` in this process (stderr
captured, or a stream that says it is a terminal) on the test plugin's
bilinear family ``(x - px)(y - py) = a``.
"""

from __future__ import annotations

import io
import json
import logging
import re
from pathlib import Path

import numpy as np
import pytest

from sosbox.cli.main import main
from sosbox.cli.progress import LogFormatter, ProgressDisplay, console, use_colour
from sosbox.engine.progress import LevelReport

TRUTH = np.array([1.5, -2.0])
#: An ANSI colour (SGR) sequence; tqdm's cursor moves are not colour.
SGR = re.compile(r"\x1b\[[0-9;]*m")
LEVEL_LINE = re.compile(r"^sosbox: level (\d+): (\d+) alive, .* (\d+) tests, .*s$")


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def _report(level: int = 3) -> LevelReport:
    leaves = {"resolved": 2, "dead_end": 1, "unfinished": 0, "inside": 0}
    return LevelReport(level, 5, leaves, 40, 400, 30, 0.5)


@pytest.fixture
def measurements(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    robots = rng.uniform(-5.0, 5.0, (12, 2))
    a = (TRUTH[0] - robots[:, 0]) * (TRUTH[1] - robots[:, 1])
    rows = [f"{float(a[i])!r},{float(robots[i, 0])!r},{float(robots[i, 1])!r}" for i in range(12)]
    path = tmp_path / "bilinear.csv"
    path.write_text("a,px,py\n" + "\n".join(rows) + "\n")
    return path


def _search(measurements: Path, out: Path, *flags: str) -> int:
    return main(
        ["search", "testplugin-bilinear", str(measurements), "--box", "-5", "-5", "5", "5",
         "--min-size", "1e-3", "-o", str(out), *flags]
    )  # fmt: skip


@pytest.mark.parametrize(
    ("tty", "no_color", "expected"),
    [(True, None, True), (True, "1", False), (True, "", True), (False, None, False)],
)
def test_colour_only_on_a_terminal_and_without_no_color(
    tty: bool, no_color: str | None, expected: bool
) -> None:
    env = {} if no_color is None else {"NO_COLOR": no_color}
    stream = Terminal() if tty else io.StringIO()
    assert use_colour(stream, env) is expected


def test_log_lines_are_coloured_only_when_asked() -> None:
    record = logging.LogRecord("sosbox.search", logging.WARNING, __file__, 1, "slow", (), None)
    assert LogFormatter(colour=False).format(record) == "sosbox: warning: slow"
    coloured = LogFormatter(colour=True).format(record)
    assert SGR.search(coloured) and SGR.sub("", coloured) == "sosbox: warning: slow"


@pytest.mark.parametrize("no_color", [None, "1"])
def test_no_color_removes_every_colour_code_from_bar_and_log_lines(
    monkeypatch: pytest.MonkeyPatch, no_color: str | None
) -> None:
    monkeypatch.delenv("NO_COLOR", raising=False)
    if no_color is not None:
        monkeypatch.setenv("NO_COLOR", no_color)
    stream = Terminal()
    log = logging.getLogger("sosbox.test")
    with (
        console(1, stream) as handler,
        ProgressDisplay(log, 1, total=2, desc="mapping", handler=handler) as shown,
    ):
        shown.level(_report(), "beacon A")
        shown.advance("beacon A: ok")
    text = stream.getvalue()
    assert "mapping:" in text and "beacon A level 3 alive 5 tests 400" in text  # the bar
    assert "sosbox: beacon A: level 3: 5 alive" in SGR.sub("", text)  # the -v line
    assert (SGR.search(text) is None) == (no_color is not None)


def test_no_bar_off_a_terminal_or_with_quiet() -> None:
    log = logging.getLogger("sosbox.test")
    for stream, level in ((io.StringIO(), 0), (Terminal(), -1)):
        with ProgressDisplay(log, level, total=3, stream=stream) as shown:
            assert shown.bar is None
            shown.level(_report())
            shown.advance()
        assert stream.getvalue() == ""


def test_console_leaves_logging_as_it_found_it() -> None:
    logger = logging.getLogger("sosbox")
    before = (list(logger.handlers), logger.level)
    with console(2, io.StringIO()) as handler:
        assert handler in logger.handlers and logger.level == logging.DEBUG
    assert (list(logger.handlers), logger.level) == before
    # The library's own handler: records go nowhere until an application configures logging.
    assert any(isinstance(h, logging.NullHandler) for h in logger.handlers)


def test_verbose_logs_one_line_per_level_with_the_result_counts(
    measurements: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.json"
    assert _search(measurements, out, "-v") == 0
    captured = capsys.readouterr()
    doc = json.loads(out.read_text())
    lines = captured.err.splitlines()
    levels = [LEVEL_LINE.match(line) for line in lines[:-1]]
    assert all(levels), lines
    assert [int(m[1]) for m in levels if m] == list(range(1, doc["stats"]["levels"] + 1))
    last = levels[-1]
    assert last is not None and int(last[2]) == 0
    if doc["stats"]["tightened"] == 0:
        assert int(last[3]) == doc["stats"]["tests"]
    assert lines[-1].startswith("sosbox: testplugin-bilinear: stop exhausted, ")
    assert "best box:" in captured.out  # -v adds to stderr, the summary is unchanged


def test_very_verbose_adds_the_counters(
    measurements: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _search(measurements, tmp_path / "r.json", "-vv") == 0
    assert "sosbox: counters: {'boxes_evaluated': " in capsys.readouterr().err


def test_quiet_prints_nothing_and_still_writes_the_result(
    measurements: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.json"
    assert _search(measurements, out, "-q") == 0
    assert capsys.readouterr() == ("", "")
    assert json.loads(out.read_text())["best"]["kind"] == "resolved"


def test_default_off_a_terminal_prints_no_progress(
    measurements: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _search(measurements, tmp_path / "r.json") == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "best box:" in captured.out


def test_a_terminal_shows_the_status_line_of_the_search(
    measurements: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("NO_COLOR", "1")
    terminal = Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    assert _search(measurements, tmp_path / "r.json") == 0
    levels = json.loads((tmp_path / "r.json").read_text())["stats"]["levels"]
    text = terminal.getvalue()
    assert f"testplugin-bilinear, level {levels} alive 0 tests " in text
    assert SGR.search(text) is None and "sosbox: level" not in text  # no -v lines


def test_quiet_and_verbose_together_is_a_usage_error(
    measurements: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        _search(measurements, tmp_path / "r.json", "-q", "-v")
    assert info.value.code == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "sosbox search: error: argument -v/--verbose: not allowed with argument -q/--quiet"
    ]
