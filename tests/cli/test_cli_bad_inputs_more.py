"""More inputs ``sosbox search`` refuses: strict numbers, subnormal values, unused backend tables,
resolutions finer than the floating-point grid, and typos answered with "did you mean".

The same contract as :mod:`test_cli_bad_inputs` (whose workspace and argument
builders this module reuses): status 2, one ``sosbox: error:`` line, nothing
written, the inputs unchanged.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from bad_input_support import Cases, assert_refused_in_process, assert_refused_in_subprocess
from test_cli_bad_inputs import BOX, GOOD, HEAD, _argv, _csv, _flags, _toml, _workspace

SUBNORMAL = "is subnormal: nonzero but below 2.225e-308"
#: The search of the workspace with another backend than auto (Clarabel's table unused).
SCS = ("--backend", "scs")

CASES: Cases = {
    # digit separators and non-ASCII digits (Python's float reads 1_5 as 15)
    "a 1_5": (_csv(HEAD + "1_5,2,3\n"), "line 2: a '1_5' is not a number (digit separators"),
    "px in fullwidth digits": (
        _csv(HEAD + "1,\uff12,3\n"),
        "line 2: px '\uff12' is not a number (only ASCII digits are accepted)",
    ),
    "--box with 1_0": (
        lambda t: _argv(t, box=("--box", "-5", "-5", "5", "1_0")),
        "argument --box: invalid float value: '1_0' (digit separators",
    ),
    "--min-size 1_0": (_flags("--min-size", "1_0"), "argument --min-size: invalid float value"),
    "--max-boxes 1_000": (_flags("--max-boxes", "1_000"), "invalid int value: '1_000'"),
    "--time-budget 6_0": (_flags("--time-budget", "6_0"), "invalid float value: '6_0'"),
    # subnormal sizes, widths, durations and corners
    "--min-size 1e-320": (
        _flags("--min-size", "1e-320"),
        f"--min-size: min_size 1e-320 {SUBNORMAL}",
    ),
    "--time-budget 1e-320": (
        _flags("--time-budget", "1e-320"),
        f"--time-budget: time_budget 1e-320 {SUBNORMAL}",
    ),
    "--box corner 1e-320": (
        lambda t: _argv(t, box=("--box", "-5", "1e-320", "5", "5")),
        f"--box: corner 1e-320 {SUBNORMAL}",
    ),
    "config: min_width 1e-320": (
        _toml("min_width = [1e-320, 0.5]\n"),
        f"min_width[0] 1e-320 {SUBNORMAL}",
    ),
    # resolutions no floating-point box reaches
    "--min-size below the resolution": (
        _flags("--min-size", "1e-40"),
        "min_size 1e-40 is below the floating-point resolution of the box (widths 10 x 10)",
    ),
    "config: min_width below the resolution": (
        _toml("min_width = [1e-30, 0.5]\n"),
        "min_width[0] (axis x) 1e-30 is below the floating-point resolution of the box",
    ),
    # tables of backends the search does not use
    "config: clarabel table, unknown option, with scs": (
        lambda t: _argv(t, *SCS, "--config", _write(t, "[backend_options.clarabel]\ntol_gap=1\n")),
        "backend 'clarabel': unknown option 'tol_gap'; did you mean",
    ),
    "config: clarabel table, wrong type, with scs": (
        lambda t: _argv(t, *SCS, "--config", _write(t, "[backend_options.clarabel]\nverbose=1\n")),
        "backend 'clarabel': option verbose must be a boolean, got 1",
    ),
    "config: cvxpy table, wrong type": (
        _toml("[backend_options.cvxpy]\nsolver = 3\n"),
        "backend 'cvxpy': option solver must be a string, got 3",
    ),
    # did you mean
    "flag typo": (_flags("--min-sise", "0.5"), "unrecognized arguments: --min-sise 0.5; did you"),
    "--verify typo": (_flags("--verify", "marign"), "'marign'; did you mean 'margin'?"),
    "--on-backend-error typo": (_flags("--on-backend-error", "stpo"), "did you mean 'stop'?"),
    "--backend typo": (_flags("--backend", "clarabl"), "did you mean 'clarabel'?"),
    "--split typo": (_flags("--split", "bisect-longst"), "did you mean 'bisect-longest'?"),
    "family typo": (
        lambda t: ["testplugin-bilinaer", str(t / "params.csv"), *BOX],
        "unknown constraint family 'testplugin-bilinaer'; did you mean 'testplugin-bilinear'?",
    ),
    "config: setting typo": (_toml("min_sise = 0.5\n"), "did you mean 'min_size'?"),
    "config: backend option typo": (
        _toml("[backend_options.batched]\nmax_iters = 5\n"),
        "backend 'batched': unknown option 'max_iters'; did you mean 'max_iter'?",
    ),
}


def _write(t: Path, content: str) -> str:
    path = t / "bad.toml"
    path.write_text(content)
    return str(path)


@pytest.mark.parametrize("case", list(CASES))
def test_more_bad_search_input_in_process(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    make, expected = CASES[case]
    t = _workspace(tmp_path)
    assert_refused_in_process("search", make(t), t, expected, capsys)


@pytest.mark.parametrize("case", ["a 1_5", "--min-size below the resolution", "family typo"])
def test_more_bad_search_input_in_a_subprocess(case: str, tmp_path: Path) -> None:
    make, expected = CASES[case]
    t = _workspace(tmp_path)
    assert_refused_in_subprocess("search", make(t), t, expected)


def test_the_good_rows_parse_as_before(tmp_path: Path) -> None:
    """The control: the workspace's rows (repr floats) are read as Python reads them."""
    from sosbox.cli.files import read_parameters

    t = _workspace(tmp_path)
    theta = read_parameters(t / "params.csv", ("a", "px", "py"))
    rows = [[float(v) for v in line.split(",")] for line in GOOD.splitlines()[1:]]
    assert theta.tolist() == rows
