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
from collections.abc import Callable
from pathlib import Path

import pytest
from bad_input_support import (
    Argv,
    Cases,
    assert_refused_in_process,
    assert_refused_in_subprocess,
    config_cases,
    csv_format_cases,
    make_fifo,
    read_only_directory,
    search_flag_cases,
    skip_unsupported,
    snapshot,
    unprivileged,
    write_file,
)

from sosbox.cli.main import main

HEAD = "beacon_id,robot_x,robot_y,range\n"
BEACON = (1.0, 1.0)
ROBOTS = [(0.0, 0.0), (3.0, 1.0), (1.0, 4.0), (-2.0, 2.0), (4.0, 4.0), (2.0, -3.0)]
ROWS = "".join(f"a,{x},{y},{math.dist((x, y), BEACON)!r}\n" for x, y in ROBOTS)


def _workspace(root: Path) -> Path:
    """The good inputs every case starts from."""
    (root / "ranges.csv").write_text(HEAD + ROWS)
    (root / "truth.csv").write_text("beacon_id,x,y\na,1,1\n")
    (root / "traj.csv").write_text(
        "t,x,y\n" + "".join(f"{k},{x},{y}\n" for k, (x, y) in enumerate(ROBOTS))
    )
    # The exact range model keeps the good run within the 200 boxes.
    (root / "good.toml").write_text(
        'min_size = 0.5\n[map]\njobs = 1\nmodel = "range"\nerror_bound = 0\n'
    )
    return root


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
    return lambda t: _argv(t, ranges=write_file(t, "bad.csv", content))


def _truth(content: str | bytes) -> Argv:
    return lambda t: _argv(t, "--truth", write_file(t, "bad_truth.csv", content))


def _trajectory(content: str | bytes) -> Argv:
    return lambda t: _argv(t, "--trajectory", write_file(t, "bad_traj.csv", content))


def _toml(content: str | bytes) -> Argv:
    return lambda t: _argv(t, "--config", write_file(t, "bad.toml", content))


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


GOOD = HEAD + ROWS
CAL = (
    '{"format": "sosbox-range-calibration", "format_version": 1, '
    '"scale": {"lo": 0.9, "hi": 1.1}, "dim": 2}'
)
CAL3 = CAL.replace('"dim": 2', '"dim": 3')
BIG = HEAD + "".join(f"a,{x * 1e160!r},{y * 1e160!r},{r * 1e160!r}\n" for x, y, r in [
    (0.0, 0.0, 1.4), (3.0, 1.0, 2.0), (1.0, 4.0, 3.0), (-2.0, 2.0, 3.2)
])  # fmt: skip

CASES: Cases = {
    # the measurement file
    "missing file": (lambda t: _argv(t, ranges="nope.csv"), "no such file"),
    "directory": (lambda t: _argv(t, ranges="."), "is a directory"),
    "NUL bytes": (_csv(GOOD + "a,1,\x002,3\n"), "contains NUL bytes"),
    "non-UTF-8 (latin-1)": (_csv(GOOD.encode() + "b\xe9,1,2,3\n".encode("latin-1")), "UTF-8"),
    **csv_format_cases(_csv, HEAD),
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
    **search_flag_cases(_flags),
    "min-size NaN": (_flags("--min-size", "nan"), "--min-size"),
    "outliers NaN": (_flags("--outliers", "nan"), "--outliers"),
    "error-bound negative": (_flags("--error-bound", "-1"), "--error-bound: error bound must be"),
    "error-bound NaN": (_flags("--error-bound", "nan"), "--error-bound"),
    "jobs -1": (_flags("--jobs", "-1"), "--jobs: jobs must be an integer >= 1, or 0 for every"),
    "jobs not an int": (_flags("--jobs", "two"), "argument --jobs: invalid int value"),
    "unknown backend": (_flags("--backend", "nosuch"), "--backend: unknown backend 'nosuch'"),
    "unknown split": (_flags("--split", "nosuch"), "--split: unknown split strategy"),
    "unknown fallback split": (_flags("--fallback-split", "nosuch"), "--fallback-split: unknown"),
    "unknown method": (_flags("--method", "nosuch"), "--method: unknown method 'nosuch'"),
    # the scale model and the auto budget
    "unknown model": (_flags("--model", "nosuch"), "argument --model: invalid choice"),
    "scale-interval reversed": (
        _flags("--model", "scale", "--scale-interval", "1.2", "0.8"),
        "--scale-interval: the scale interval must have LO < HI",
    ),
    "scale-interval zero": (
        _flags("--model", "scale", "--scale-interval", "0", "1.2"),
        "--scale-interval: a scale bound must be > 0",
    ),
    "scale-interval negative": (
        _flags("--model", "scale", "--scale-interval", "-0.5", "1.2"),
        "--scale-interval: a scale bound must be > 0",
    ),
    "scale-interval NaN": (
        _flags("--model", "scale", "--scale-interval", "nan", "1.2"),
        "--scale-interval: a scale bound must be a finite number",
    ),
    "scale-interval one number": (
        _flags("--model", "scale", "--scale-interval", "0.9"),
        "--scale-interval: expected 2 arguments",
    ),
    "scale-interval with --model range": (
        _flags("--model", "range", "--scale-interval", "0.9", "1.1"),
        "--scale-interval: needs --model scale",
    ),
    "scale with scale-interval": (
        _flags("--scale", "0.93", "--scale-interval", "0.9", "1.1"),
        "--scale: a known scale cannot be combined with --scale-interval",
    ),
    "scale with --model scale": (
        _flags("--scale", "0.93", "--model", "scale"),
        "--scale: a known scale cannot be combined with --model scale",
    ),
    "scale zero": (_flags("--scale", "0"), "--scale: the scale must be > 0"),
    "scale NaN": (_flags("--scale", "nan"), "--scale: the scale must be a finite number"),
    "scale-resolution 0": (
        _flags("--model", "scale", "--scale-resolution", "0"),
        "--scale-resolution: the scale resolution must be > 0",
    ),
    "scale-resolution NaN": (
        _flags("--model", "scale", "--scale-resolution", "nan"),
        "--scale-resolution: the scale resolution must be a finite number",
    ),
    "outliers auto:-1": (
        _flags("--outliers", "auto:-1"),
        "--outliers: auto:K needs a number K >= 0",
    ),
    "outliers auto:x": (_flags("--outliers", "auto:x"), "--outliers: auto:K needs a number K >= 0"),
    "outliers auto:nan": (_flags("--outliers", "auto:nan"), "--outliers: auto:K needs a number"),
    "outliers text": (_flags("--outliers", "many"), "--outliers: expected a fraction in [0, 1)"),
    "calibration: missing file": (
        _flags("--model", "scale", "--calibration", "no-cal.json"),
        "no-cal.json",
    ),
    "calibration with scale-interval": (
        lambda t: _argv(
            t,
            *("--model", "scale", "--scale-interval", "0.9", "1.1"),
            *("--calibration", write_file(t, "cal.json", CAL)),
        ),
        "--calibration: cannot be combined with --scale-interval",
    ),
    "calibration of 3D data": (
        lambda t: _argv(t, "--model", "scale", "--calibration", write_file(t, "cal.json", CAL3)),
        "the calibration was made from 3-D data",
    ),
    "-o is the calibration file": (
        lambda t: [
            *_argv(
                t, "--model", "scale", "--calibration", write_file(t, "cal.json", CAL), out=None
            ),
            *("-o", str(t / "cal.json")),
        ],
        "(--calibration)",
    ),
    "config: unknown model": (_toml('[map]\nmodel = "nosuch"\n'), "unknown model 'nosuch'"),
    "config: bad scale_interval": (
        _toml('[map]\nmodel = "scale"\nscale_interval = [1.1, 0.9]\n'),
        "scale_interval: the scale interval must have LO < HI",
    ),
    "config: scale with model scale": (
        _toml('[map]\nmodel = "scale"\nscale = 0.93\n'),
        "a known scale cannot be combined with",
    ),
    "config: scale_resolution text": (
        _toml('[map]\nmodel = "scale"\nscale_resolution = "fine"\n'),
        "scale_resolution: the scale resolution must be a finite number",
    ),
    "unknown beacon": (_flags("--beacon", "zz"), "beacon 'zz' has no measurements"),
    "huge coordinates (1e160)": (_csv(BIG), "too large"),
    "error bound 1e308": (_flags("--error-bound", "1e308"), "too large"),
    # --config
    "config: missing file": (lambda t: _argv(t, "--config", str(t / "no.toml")), "cannot read"),
    **config_cases(_toml),
    "config: unknown [map] key": (_toml("[map]\nfoo = 1\n"), "unknown [map] option 'foo'"),
    "config: wrong type": (_toml('[map]\njobs = "two"\n'), "jobs must be an integer >= 1"),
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
    "-o is a FIFO": (_output(make_fifo), "is not a regular file"),
    "-o where os.access lies (/proc)": (_output(lambda t: "/proc/r.json"), "cannot write /proc"),
    "--plot not .png, .svg or .pdf": (
        _output(lambda t: str(t / "fig.jpg"), "--plot"),
        "must end in .png, .svg or .pdf",
    ),
    "--plot is a directory": (
        _output(_directory("figs.png"), "--plot"),
        "--plot: {t}/figs.png is a directory, not a file",
    ),
}


#: Cases that fail today for reasons fixed elsewhere (strict: they must fail).
XFAIL: dict[str, str] = {}


def _case(case: str) -> tuple[Argv, str]:
    skip_unsupported(case)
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
    assert_refused_in_process("map", argv, t, expected.replace("{t}", str(t)), capsys)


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
    assert_refused_in_subprocess("map", argv, t, expected.replace("{t}", str(t)))


@pytest.mark.parametrize("flag", ["-o", "--plot"])
def test_read_only_output_directory_is_refused_before_the_search(flag: str, tmp_path: Path) -> None:
    prefix = unprivileged()
    t = _workspace(tmp_path)
    with read_only_directory(t / "locked") as locked:
        target = locked / ("r.json" if flag == "-o" else "fig.png")
        argv = [*_argv(t, out=None, plot=None), flag, str(target)]
        expected = f"{flag}: cannot write {target}"
        assert "Permission denied" in assert_refused_in_subprocess("map", argv, t, expected, prefix)


def test_the_good_workspace_maps(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The control: with the cases' defaults and every input, the run writes both outputs."""
    t = _workspace(tmp_path)
    before = snapshot(t)
    assert main(["map", *_argv(t, *_inputs(t))]) == 0
    after = snapshot(t)
    assert sorted(set(after) - set(before)) == ["out", "out/fig.png", "out/result.json"]
    assert all(after[k] == v for k, v in before.items())
