"""More inputs ``sosbox map`` refuses: strict numbers, subnormal values, unused backend tables,
resolutions finer than the floating-point grid, and typos answered with "did you mean".

The same contract as :mod:`test_bad_inputs` (whose workspace and argument
builders this module reuses): status 2, one ``sosbox: error:`` line, nothing
written, the inputs unchanged.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from bad_input_support import Cases, assert_refused_in_process, assert_refused_in_subprocess
from test_bad_inputs import GOOD, _csv, _flags, _toml, _trajectory, _truth, _workspace

SUBNORMAL = "is subnormal: nonzero but below 2.225e-308"
SCALE = ("--model", "scale")

CASES: Cases = {
    # digit separators and non-ASCII digits (Python's float reads 1_3 as 13)
    "range 1_3": (_csv(GOOD + "a,1,2,1_3\n"), "line 8: range '1_3' is not a number (digit separ"),
    "robot_x in Arabic-Indic digits": (
        _csv(GOOD + "a,\u0661,2,3\n"),
        "line 8: robot_x '\u0661' is not a number (only ASCII digits are accepted)",
    ),
    "truth: x 1_0": (_truth("beacon_id,x,y\na,1_0,1\n"), "line 2: x '1_0' is not a number"),
    "trajectory: x 1_5": (_trajectory("t,x,y\n0,1_5,1\n"), "line 2: x '1_5' is not a number"),
    "--error-bound 1_0": (
        _flags("--error-bound", "1_0"),
        "argument --error-bound: invalid float value: '1_0' (digit separators",
    ),
    "--box with 5_0": (_flags("--box", "0", "0", "5_0", "5"), "invalid float value: '5_0'"),
    "--jobs 1_0": (_flags("--jobs", "1_0"), "argument --jobs: invalid int value: '1_0'"),
    "--max-boxes 2_00": (_flags("--max-boxes", "2_00"), "invalid int value: '2_00'"),
    "--outliers 0.1_5": (_flags("--outliers", "0.1_5"), "got '0.1_5' (digit separators"),
    "--outliers auto:1_0": (_flags("--outliers", "auto:1_0"), "auto:K needs a number K >= 0"),
    # subnormal lengths, bounds, scales and sizes
    "range subnormal": (_csv(GOOD + "a,1,2,1e-320\n"), f"line 8: range 1e-320 {SUBNORMAL}"),
    "robot_y subnormal": (_csv(GOOD + "a,1,-4e-315,3\n"), f"line 8: robot_y -4e-315 {SUBNORMAL}"),
    "--scale 1e-320": (_flags("--scale", "1e-320"), f"--scale: the scale 1e-320 {SUBNORMAL}"),
    "--min-size 1e-320": (
        _flags("--min-size", "1e-320"),
        f"--min-size: min_size 1e-320 {SUBNORMAL}",
    ),
    "--error-bound 1e-320": (
        _flags("--error-bound", "1e-320"),
        f"--error-bound: error bound 1e-320 {SUBNORMAL}",
    ),
    "--time-budget 1e-320": (_flags("--time-budget", "1e-320"), f"time_budget 1e-320 {SUBNORMAL}"),
    "--scale-interval 1e-320 1.2": (
        _flags(*SCALE, "--scale-interval", "1e-320", "1.2"),
        f"--scale-interval: a scale bound 1e-320 {SUBNORMAL}",
    ),
    "--scale-resolution 1e-320": (
        _flags(*SCALE, "--scale-resolution", "1e-320"),
        f"--scale-resolution: the scale resolution 1e-320 {SUBNORMAL}",
    ),
    "--box corner 1e-320": (
        _flags("--box", "1e-320", "0", "5", "5"),
        f"--box: box corner 1e-320 {SUBNORMAL}",
    ),
    "config: error_bound 1e-320": (_toml("[map]\nerror_bound = 1e-320\n"), SUBNORMAL),
    "config: min_size 1e-320": (_toml("min_size = 1e-320\n"), f"min_size 1e-320 {SUBNORMAL}"),
    "config: a box corner written as text": (
        _toml('[map]\nbox = [["0", 0], [5, 5]]\n'),
        "box must be [[lo...], [hi...]]",
    ),
    # tables of backends the search does not use (auto decides separable families itself)
    "config: clarabel table, unknown option, under auto": (
        _toml("[backend_options.clarabel]\nmax_iterr = 50\n"),
        "backend 'clarabel': unknown option 'max_iterr'; did you mean 'max_iter'?",
    ),
    "config: clarabel table, wrong type, under auto": (
        _toml('[backend_options.clarabel]\nmax_iter = "fifty"\n'),
        "backend 'clarabel': option max_iter must be an integer >= 0, got 'fifty'",
    ),
    "config: clarabel pass-through setting, wrong type": (
        _toml('[backend_options.clarabel]\ntol_gap_abs = "tiny"\n'),
        "backend 'clarabel': bad value for 'tol_gap_abs'",
    ),
    "config: cvxpy table, wrong type, under auto": (
        _toml("[backend_options.cvxpy]\nrebuild = 3\n"),
        "backend 'cvxpy': option rebuild must be a boolean, got 3",
    ),
    "config: auto's fallback_options": (
        _toml("[backend_options.auto]\nfallback_options = { max_itr = 5 }\n"),
        "backend 'auto': fallback_options: backend 'clarabel': unknown option 'max_itr'",
    ),
    "config: auto's unknown fallback, separable family": (
        _toml('[backend_options.auto]\nfallback = "mosek"\n'),
        "backend 'auto': unknown fallback 'mosek'",
    ),
    # resolutions no floating-point box reaches
    "--min-size below the resolution": (
        _flags("--min-size", "1e-40"),
        "beacon 'a': min_size 1e-40 is below the floating-point resolution of the box",
    ),
    "--scale-resolution below the resolution": (
        _flags(*SCALE, "--scale-resolution", "1e-20"),
        "min_width[2] (axis s) 1e-20 is below the floating-point resolution of the box",
    ),
    # did you mean
    "flag typo": (_flags("--min-sise", "0.5"), "--min-sise 0.5; did you mean --min-size?"),
    "two flag typos": (
        _flags("--min-sise", "0.5", "--erorr-bound", "1"),
        "did you mean --min-size for --min-sise, --error-bound for --erorr-bound?",
    ),
    "--backend typo": (_flags("--backend", "clarabl"), "did you mean 'clarabel'? (available:"),
    "--split typo": (_flags("--split", "quadd"), "--split: unknown split strategy 'quadd'; did"),
    "--fallback-split typo": (_flags("--fallback-split", "ofset"), "did you mean 'offset'?"),
    "--method typo": (_flags("--method", "trilatt"), "did you mean 'trilat'? (choose from"),
    "--model typo": (_flags("--model", "scal"), "invalid choice: 'scal'; did you mean 'scale'?"),
    "--executor typo": (_flags("--executor", "dsk"), "did you mean 'dask'?"),
    "config: [map] key typo": (_toml("[map]\njbos = 2\n"), "'jbos'; did you mean 'jobs'?"),
    "config: setting typo": (_toml("min_sise = 0.5\n"), "'min_sise'; did you mean 'min_size'?"),
    "config: [map] model typo": (_toml('[map]\nmodel = "scal"\n'), "did you mean 'scale'?"),
    "config: table of a mistyped backend": (
        _toml("[backend_options.clarabl]\nmax_iter = 5\n"),
        "[backend_options.clarabl]: no backend of that name is registered; "
        "did you mean 'clarabel'?",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_more_bad_map_input_in_process(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    make, expected = CASES[case]
    t = _workspace(tmp_path)
    assert_refused_in_process("map", make(t), t, expected, capsys)


@pytest.mark.parametrize("case", ["range 1_3", "--scale 1e-320", "flag typo"])
def test_more_bad_map_input_in_a_subprocess(case: str, tmp_path: Path) -> None:
    make, expected = CASES[case]
    t = _workspace(tmp_path)
    assert_refused_in_subprocess("map", make(t), t, expected)
