"""``sosbox map`` refuses bad input: status 2, one stderr line, nothing written, inputs intact.

Every case runs in-process through :func:`sosbox.cli.main.main`; a few also as
a real ``sosbox`` subprocess, to prove that no traceback leaks.  The whole
working directory (inputs and outputs, hidden temporary files included) is
compared byte for byte before and after.  Each run asks for both outputs,
``-o`` and ``--plot``.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest

from sosbox.cli.main import main

ERROR_LINE = re.compile(r"^sosbox( \w+)?: error: ")
HEAD = "beacon_id,robot_x,robot_y,range\n"
BEACON = (1.0, 1.0)
ROBOTS = [(0.0, 0.0), (3.0, 1.0), (1.0, 4.0), (-2.0, 2.0), (4.0, 4.0), (2.0, -3.0)]
ROWS = "".join(f"a,{x},{y},{math.dist((x, y), BEACON)!r}\n" for x, y in ROBOTS)
State = dict[str, tuple[str, object]]
Argv = Callable[[Path], list[str]]


def _workspace(root: Path) -> Path:
    """The good inputs every case starts from."""
    (root / "ranges.csv").write_text(HEAD + ROWS)
    (root / "truth.csv").write_text("beacon_id,x,y\na,1,1\n")
    (root / "traj.csv").write_text(
        "t,x,y\n" + "".join(f"{k},{x},{y}\n" for k, (x, y) in enumerate(ROBOTS))
    )
    (root / "good.toml").write_text("min_size = 0.5\n[map]\njobs = 1\n")
    return root


def _write(root: Path, name: str, content: str | bytes) -> str:
    path = root / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return str(path)


def _argv(
    t: Path,
    *extra: str,
    ranges: str = "ranges.csv",
    out: str | None = "out/result.json",
    plot: str | None = "out/fig.png",
) -> list[str]:
    args = [str(t / ranges), "--quiet", "--max-boxes", "200", *extra]
    if out is not None:
        args += ["-o", str(t / out)]
    if plot is not None:
        args += ["--plot", str(t / plot)]
    return args


def _csv(content: str | bytes) -> Argv:
    return lambda t: _argv(t, ranges=_write(t, "bad.csv", content))


def _truth(content: str | bytes) -> Argv:
    return lambda t: _argv(t, "--truth", _write(t, "bad_truth.csv", content))


def _trajectory(content: str | bytes) -> Argv:
    return lambda t: _argv(t, "--trajectory", _write(t, "bad_traj.csv", content))


def _toml(content: str | bytes) -> Argv:
    return lambda t: _argv(t, "--config", _write(t, "bad.toml", content))


def _flags(*extra: str) -> Argv:
    return lambda t: _argv(t, *extra)


def _inputs(t: Path) -> list[str]:
    names = ("--truth", "truth.csv", "--trajectory", "traj.csv", "--config", "good.toml")
    return [n if n.startswith("--") else str(t / n) for n in names]


def _output(make: Callable[[Path], str], flag: str = "-o") -> Argv:
    """All inputs given, and ``flag`` set to ``make(t)``."""

    def argv(t: Path) -> list[str]:
        if flag == "-o":
            return [*_argv(t, *_inputs(t), out=None), flag, make(t)]
        return [*_argv(t, *_inputs(t), plot=None), flag, make(t)]

    return argv


def _symlink(target: str, name: str) -> Callable[[Path], str]:
    def make(t: Path) -> str:
        (t / name).symlink_to(t / target)
        return str(t / name)

    return make


def _hardlink(target: str, name: str) -> Callable[[Path], str]:
    def make(t: Path) -> str:
        os.link(t / target, t / name)
        return str(t / name)

    return make


def _directory(name: str) -> Callable[[Path], str]:
    def make(t: Path) -> str:
        (t / name).mkdir()
        return str(t / name)

    return make


def _fifo(t: Path) -> str:
    os.mkfifo(t / "pipe.json")
    return str(t / "pipe.json")


GOOD = HEAD + ROWS
BIG = HEAD + "".join(f"a,{x * 1e160!r},{y * 1e160!r},{r * 1e160!r}\n" for x, y, r in [
    (0.0, 0.0, 1.4), (3.0, 1.0, 2.0), (1.0, 4.0, 3.0), (-2.0, 2.0, 3.2)
])  # fmt: skip

CASES: dict[str, tuple[Argv, str]] = {
    # the measurement file
    "missing file": (lambda t: _argv(t, ranges="nope.csv"), "no such file"),
    "directory": (lambda t: _argv(t, ranges="."), "is a directory"),
    "empty file": (_csv(""), "the file is empty"),
    "binary file": (_csv(bytes(range(256)) * 4), "not a text (UTF-8) CSV file"),
    "NUL bytes": (_csv(GOOD + "a,1,\x002,3\n"), "contains NUL bytes"),
    "non-UTF-8 (latin-1)": (_csv(GOOD.encode() + "b\xe9,1,2,3\n".encode("latin-1")), "UTF-8"),
    "header only": (_csv(HEAD), "no measurements (only a header row)"),
    "wrong columns": (_csv("id,x,y,r\na,1,2,3\n"), "missing columns beacon_id, robot_x"),
    "missing column": (_csv("beacon_id,robot_x,range\na,1,2\n"), "missing column robot_y"),
    "repeated column": (_csv("beacon_id,robot_x,robot_y,range,robot_x\n"), "column robot_x"),
    "too many fields": (_csv(GOOD + "a,1,2,3,4\n"), "line 8: 5 fields, the header has 4"),
    "NaN range": (_csv(GOOD + "a,1,2,nan\n"), "line 8: range is 'nan', not a finite"),
    "inf position": (_csv(GOOD + "a,inf,2,3\n"), "line 8: robot_x is 'inf'"),
    "text value": (_csv(GOOD + "a,1,two,3\n"), "line 8: robot_y 'two' is not a number"),
    "empty value": (_csv(GOOD + "a,1,2,\n"), "line 8: range is empty"),
    "negative range": (_csv(GOOD + "a,1,2,-3\n"), "line 8: range -3 is negative"),
    "empty beacon id": (_csv(GOOD + ",1,2,3\n"), "line 8: beacon_id is empty"),
    "mixed 2D and 3D": (
        _csv("beacon_id,robot_x,robot_y,robot_z,range\na,1,2,3,4\na,1,2,,4\n"),
        "line 3: robot_z is empty",
    ),
    "too few measurements": (_csv(HEAD + "a,0,0,1\na,1,0,1\n"), "too few measurements"),
    "one robot position": (_csv(HEAD + "a,1,1,5\n" * 5), "only 1 distinct robot position"),
    "unclosed quote": (_csv(GOOD + 'a,1,"2,3\n'), "line 8: malformed CSV"),
    "error after a multi-line field": (
        _csv('beacon_id,robot_x,robot_y,range,note\na,0,0,1.4,"one\ntwo"\na,1,x,3,\n'),
        "line 4: robot_y 'x' is not a number",
    ),
    # --box and the numeric flags
    "box: wrong count": (_flags("--box", "0", "0", "1"), "--box: needs 4 numbers"),
    "box: wrong dim": (_flags("--box", "0", "0", "0", "5", "5", "5"), "is 2D (4 numbers needed)"),
    "box: lo > hi": (_flags("--box", "5", "0", "0", "5"), "--box: box is empty or inverted"),
    "box: NaN": (_flags("--box", "nan", "0", "5", "5"), "--box: box corners must be finite"),
    "box: text": (_flags("--box", "0", "0", "five", "5"), "invalid float value: 'five'"),
    "min-size negative": (_flags("--min-size", "-1"), "--min-size: min_size must be > 0"),
    "min-size NaN": (_flags("--min-size", "nan"), "--min-size"),
    "outliers 1": (_flags("--outliers", "1"), "--outliers: outlier_fraction must be in [0, 1)"),
    "outliers NaN": (_flags("--outliers", "nan"), "--outliers"),
    "error-bound negative": (_flags("--error-bound", "-1"), "--error-bound: error bound must be"),
    "error-bound NaN": (_flags("--error-bound", "nan"), "--error-bound"),
    "jobs 0": (_flags("--jobs", "0"), "--jobs: jobs must be a positive integer"),
    "jobs -1": (_flags("--jobs", "-1"), "--jobs: jobs must be a positive integer"),
    "jobs not an int": (_flags("--jobs", "two"), "argument --jobs: invalid int value"),
    "max-boxes 0": (_flags("--max-boxes", "0"), "--max-boxes: max_boxes must be a positive"),
    "time-budget -1": (_flags("--time-budget", "-1"), "--time-budget: time_budget must be > 0"),
    "unknown backend": (_flags("--backend", "nosuch"), "--backend: unknown backend 'nosuch'"),
    "unknown split": (_flags("--split", "nosuch"), "--split: unknown split strategy"),
    "unknown fallback split": (_flags("--fallback-split", "nosuch"), "--fallback-split: unknown"),
    "unknown method": (_flags("--method", "nosuch"), "--method: unknown method 'nosuch'"),
    "unknown beacon": (_flags("--beacon", "zz"), "beacon 'zz' has no measurements"),
    "unknown flag": (_flags("--frobnicate"), "unrecognized arguments: --frobnicate"),
    "huge coordinates (1e160)": (_csv(BIG), "too large"),
    "error bound 1e308": (_flags("--error-bound", "1e308"), "too large"),
    # --config
    "config: missing file": (lambda t: _argv(t, "--config", str(t / "no.toml")), "cannot read"),
    "config: TOML syntax error": (_toml("min_size = \n"), "invalid TOML"),
    "config: binary file": (_toml(b"\xff\xfe\x00\x01garbage"), "bad.toml: "),
    "config: unknown key": (_toml("frobnicate = 1\n"), "unknown setting 'frobnicate'"),
    "config: unknown [map] key": (_toml("[map]\nfoo = 1\n"), "unknown [map] option 'foo'"),
    "config: wrong type": (_toml('[map]\njobs = "two"\n'), "jobs must be a positive integer"),
    "config: bad box": (_toml("[map]\nbox = [1, 2]\n"), "box must be [[lo...], [hi...]]"),
    "config: [map] not a table": (_toml("map = 3\n"), "[map] must be a table"),
    # --truth and --trajectory
    "truth: missing file": (lambda t: _argv(t, "--truth", str(t / "no.csv")), "no such file"),
    "truth: non-UTF-8": (_truth("beacon_id,x,y\n\xe9,1,1\n".encode("latin-1")), "UTF-8"),
    "truth: wrong dim": (_truth("beacon_id,x,y,z\na,1,1,1\n"), "the truth file has a z column"),
    "truth: wrong columns": (_truth("beacon_id,lat,lon\na,1,1\n"), "missing columns x, y"),
    "truth: listed twice": (_truth("beacon_id,x,y\na,1,1\na,2,2\n"), "'a' is listed twice"),
    "truth: no position for a beacon": (_truth("beacon_id,x,y\nq,1,1\n"), "'q' has no"),
    "truth: NaN": (_truth("beacon_id,x,y\na,nan,1\n"), "line 2: x is 'nan'"),
    "trajectory: text value": (_trajectory("t,x,y\n0,1,one\n"), "line 2: y 'one' is not"),
    "trajectory: header only": (_trajectory("t,x,y\n"), "no trajectory points"),
    # outputs
    "-o is the measurements": (_output(lambda t: str(t / "ranges.csv")), "is the input file"),
    "-o is the measurements via ./": (
        _output(lambda t: f"{t}/./ranges.csv"),
        "(MEASUREMENTS.csv)",
    ),
    "-o is a symlink to the measurements": (
        _output(_symlink("ranges.csv", "link.json")),
        "is the input file",
    ),
    "-o is a hard link to the measurements": (
        _output(_hardlink("ranges.csv", "hard.json")),
        "is the input file",
    ),
    "-o is the truth file": (_output(lambda t: str(t / "truth.csv")), "(--truth)"),
    "-o is the trajectory": (_output(lambda t: str(t / "traj.csv")), "(--trajectory)"),
    "-o is the config file": (_output(lambda t: str(t / "good.toml")), "(--config)"),
    "--plot is the measurements": (
        _output(lambda t: str(t / "ranges.csv"), "--plot"),
        "is the input file",
    ),
    "--plot is a .png symlink to the trajectory": (
        _output(_symlink("traj.csv", "traj.png"), "--plot"),
        "(--trajectory)",
    ),
    "--plot is a .png hard link to the truth": (
        _output(_hardlink("truth.csv", "truth.png"), "--plot"),
        "(--truth)",
    ),
    "-o is --plot": (
        lambda t: [*_argv(t, out="out/f.png", plot="out/./f.png")],
        "-o and --plot name the same file",
    ),
    "-o is a directory": (_output(lambda t: str(t)), "-o: {t} is a directory, not a file"),
    "-o under a regular file": (
        _output(lambda t: str(t / "ranges.csv" / "r.json")),
        "is not a directory",
    ),
    "-o is a FIFO": (_output(_fifo), "is not a regular file"),
    "-o where os.access lies (/proc)": (_output(lambda t: "/proc/r.json"), "cannot write /proc"),
    "--plot not .png": (_output(lambda t: str(t / "fig.pdf"), "--plot"), "must end in .png"),
    "--plot is a directory": (
        _output(_directory("figs.png"), "--plot"),
        "--plot: {t}/figs.png is a directory, not a file",
    ),
}


#: Cases that fail today for reasons fixed elsewhere (strict: they must fail).
XFAIL: dict[str, str] = {}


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


def run_in_process(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str]]:
    """``sosbox map ARGV``: the status and the stderr lines (warnings counted as lines)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            status = main(["map", *argv])
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else 1
    lines = capsys.readouterr().err.splitlines()
    return status, lines + [f"{w.category.__name__}: {w.message}" for w in caught]


def run_subprocess(argv: list[str], prefix: tuple[str, ...] = ()) -> tuple[int, list[str]]:
    """``sosbox map ARGV`` as a real process (``prefix``: e.g. a privilege dropper)."""
    script = Path(sys.executable).with_name("sosbox")
    proc = subprocess.run(
        [*prefix, str(script), "map", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert "Traceback" not in proc.stderr
    return proc.returncode, proc.stderr.splitlines()


def assert_refused(status: int, lines: list[str], expected: str) -> None:
    assert status == 2, lines
    assert len(lines) == 1, lines
    assert ERROR_LINE.match(lines[0]), lines[0]
    assert expected in lines[0], lines[0]


def _case(case: str) -> tuple[Argv, str]:
    if "FIFO" in case and not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    if "/proc" in case and not Path("/proc/self").is_dir():
        pytest.skip("no /proc file system")
    return CASES[case]


def _marked(case: str) -> object:
    if case in XFAIL:
        return pytest.param(case, marks=pytest.mark.xfail(strict=True, reason=XFAIL[case]))
    return case


@pytest.mark.parametrize("case", [_marked(c) for c in CASES])
def test_bad_map_input_in_process(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    make, expected = _case(case)
    t = _workspace(tmp_path)
    argv = make(t)
    before = snapshot(t)
    status, lines = run_in_process(argv, capsys)
    assert_refused(status, lines, expected.replace("{t}", str(t)))
    assert snapshot(t) == before


SUBPROCESS_CASES = [
    "binary file",
    "NaN range",
    "-o is a hard link to the measurements",
    "--plot is a .png symlink to the trajectory",
    "config: binary file",
    "huge coordinates (1e160)",
]


@pytest.mark.parametrize("case", [_marked(c) for c in SUBPROCESS_CASES])
def test_bad_map_input_in_a_subprocess(case: str, tmp_path: Path) -> None:
    make, expected = _case(case)
    t = _workspace(tmp_path)
    argv = make(t)
    before = snapshot(t)
    assert_refused(*run_subprocess(argv), expected.replace("{t}", str(t)))
    assert snapshot(t) == before


def unprivileged() -> tuple[str, ...]:
    """A command prefix under which permission bits bind (root keeps CAP_DAC_OVERRIDE)."""
    if os.geteuid() != 0:
        return ()
    if shutil.which("setpriv") is None:
        pytest.skip("running as root without setpriv: a read-only directory is writable")
    caps = "-dac_override,-dac_read_search"
    return ("setpriv", f"--inh-caps={caps}", f"--bounding-set={caps}", "--")


@pytest.mark.parametrize("flag", ["-o", "--plot"])
def test_read_only_output_directory_is_refused_before_the_search(flag: str, tmp_path: Path) -> None:
    prefix = unprivileged()
    t = _workspace(tmp_path)
    locked = t / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    target = locked / ("r.json" if flag == "-o" else "fig.png")
    try:
        before = snapshot(t)
        status, lines = run_subprocess([*_argv(t, out=None, plot=None), flag, str(target)], prefix)
        assert_refused(status, lines, f"{flag}: cannot write {target}")
        assert "Permission denied" in lines[0]
        assert snapshot(t) == before
    finally:
        locked.chmod(0o755)


def test_the_good_workspace_maps(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The control: with the cases' defaults and every input, the run writes both outputs."""
    t = _workspace(tmp_path)
    before = snapshot(t)
    assert main(["map", *_argv(t, *_inputs(t))]) == 0
    after = snapshot(t)
    assert sorted(set(after) - set(before)) == ["out", "out/fig.png", "out/result.json"]
    assert all(after[k] == v for k, v in before.items())
