"""``sosbox search`` refuses bad input: status 2, one stderr line, nothing written, inputs intact.

Every case runs in-process through :func:`sosbox.cli.main.main`; a few also as
a real ``sosbox`` subprocess, to prove that no traceback leaks.  The whole
working directory (inputs and outputs, hidden temporary files included) is
compared byte for byte before and after.  The end of the module tests the
atomic writer itself: interrupted and killed writes.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np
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
    unprivileged,
    write_file,
)

from sosbox.cli.files import (
    STALE_AFTER,
    check_writable,
    prepare,
    remove_stale_temporaries,
    write_atomically,
    write_together,
)
from sosbox.cli.main import main
from sosbox.errors import ConfigError

FAMILY = "testplugin-bilinear"
BOX = ["--box", "-5", "-5", "5", "5"]
HEAD = "a,px,py\n"


def _good_rows() -> str:
    rng = np.random.default_rng(0)
    robots = rng.uniform(-5.0, 5.0, (12, 2))
    a = (1.5 - robots[:, 0]) * (-2.0 - robots[:, 1])
    return "".join(
        f"{float(a[i])!r},{float(robots[i, 0])!r},{float(robots[i, 1])!r}\n" for i in range(12)
    )


GOOD = HEAD + _good_rows()


def _workspace(root: Path) -> Path:
    """The good inputs every case starts from: ``params.csv`` and ``good.toml``."""
    (root / "params.csv").write_text(GOOD)
    (root / "good.toml").write_text("min_size = 0.5\n")
    return root


def _argv(
    t: Path,
    *extra: str,
    params: str = "params.csv",
    out: str | None = "out/result.json",
    box: tuple[str, ...] = tuple(BOX),
) -> list[str]:
    args = [FAMILY, str(t / params), *box, *extra]
    return [*args, "-o", str(t / out)] if out is not None else args


def _csv(content: str | bytes) -> Argv:
    return lambda t: _argv(t, params=write_file(t, "bad.csv", content))


def _toml(content: str | bytes) -> Argv:
    return lambda t: _argv(t, "--config", write_file(t, "bad.toml", content))


def _flags(*extra: str) -> Argv:
    return lambda t: _argv(t, *extra)


def _output(make: Callable[[Path], str], *extra: str) -> Argv:
    return lambda t: [*_argv(t, *extra, out=None), "-o", make(t)]


def _symlink(t: Path) -> str:
    (t / "link.json").symlink_to(t / "params.csv")
    return str(t / "link.json")


def _hardlink(t: Path) -> str:
    os.link(t / "params.csv", t / "hard.json")
    return str(t / "hard.json")


def _under_a_file(t: Path) -> str:
    return str(t / "params.csv" / "result.json")


def _in_proc(t: Path) -> str:
    return "/proc/sosbox-test-result.json"


CASES: Cases = {
    # the parameters file
    "missing file": (lambda t: _argv(t, params="nope.csv"), "no such file"),
    "directory": (lambda t: _argv(t, params="."), "is a directory"),
    "blank lines only": (_csv("\n \n\n"), "the file is empty"),
    "NUL bytes": (_csv(HEAD + "1,2,\x003\n"), "contains NUL bytes"),
    "non-UTF-8 (latin-1)": (_csv(HEAD.encode() + "1,2,3 \xe9\n".encode("latin-1")), "UTF-8"),
    "UTF-16": (_csv(GOOD.encode("utf-16")), "not a text (UTF-8) CSV file"),
    **csv_format_cases(_csv, HEAD),
    "missing column": (_csv("px,py\n1,2\n"), "missing column a"),
    "wrong columns": (_csv("x,y,z\n1,2,3\n"), "missing column px"),
    "repeated column": (_csv("a,px,px,py\n1,2,2,3\n"), "line 1: column px appears more than once"),
    "too many fields": (_csv(HEAD + "1,2,3\n1,2,3,4\n"), "line 3: 4 fields, the header has 3"),
    "too few fields": (_csv(HEAD + "1,2\n"), "line 2: 2 fields, the header has 3"),
    "NaN": (_csv(HEAD + "1,2,3\nnan,2,3\n"), "line 3: a is 'nan', not a finite number"),
    "inf": (_csv(HEAD + "1,-inf,3\n"), "line 2: px is '-inf', not a finite number"),
    "text value": (_csv(HEAD + "1,2,three\n"), "line 2: py 'three' is not a number"),
    "empty value": (_csv(HEAD + "1,,3\n"), "line 2: px '' is not a number"),
    "unclosed quote": (_csv(HEAD + '1,2,"3\n4,5,6\n'), "line 2: malformed CSV"),
    "error after a multi-line field": (
        _csv('a,px,py,note\n1,2,3,"two\nlines"\n1,x,3,ok\n'),
        "line 4: px 'x' is not a number",
    ),
    # --box and the family
    "unknown family": (lambda t: ["nosuch", str(t / "params.csv"), *BOX], "'nosuch'"),
    "box: too few numbers": (lambda t: _argv(t, box=("--box", "0", "0", "1")), "3 numbers given"),
    "box: too many numbers": (
        lambda t: _argv(t, box=("--box", "0", "0", "0", "1", "1", "1")),
        "6 numbers given",
    ),
    "box: lo > hi": (lambda t: _argv(t, box=("--box", "1", "0", "0", "1")), "--box: box is empty"),
    "box: NaN": (lambda t: _argv(t, box=("--box", "nan", "0", "1", "1")), "--box: box corners"),
    "box: inf": (lambda t: _argv(t, box=("--box", "0", "0", "1", "inf")), "--box: box corners"),
    "box: text": (
        lambda t: _argv(t, box=("--box", "0", "zero", "1", "1")),
        "argument --box: invalid float value: 'zero'",
    ),
    "box: missing": (lambda t: _argv(t, box=()), "the following arguments are required: --box"),
    # numeric and named flags
    **search_flag_cases(_flags),
    "min-size zero": (_flags("--min-size", "0"), "--min-size: min_size must be > 0"),
    "min-size NaN": (_flags("--min-size", "nan"), "--min-size: min_size must be a finite"),
    "outliers > 1": (_flags("--outliers", "1.5"), "--outliers"),
    "outliers negative": (_flags("--outliers", "-0.1"), "--outliers"),
    "max-boxes -1": (_flags("--max-boxes", "-1"), "--max-boxes"),
    "max-boxes not an int": (_flags("--max-boxes", "1.5"), "invalid int value: '1.5'"),
    "time-budget 0": (_flags("--time-budget", "0"), "--time-budget"),
    "unknown backend": (_flags("--backend", "nosuch"), "unknown backend 'nosuch'"),
    "unknown split": (_flags("--split", "nosuch"), "unknown split strategy 'nosuch'"),
    "unknown fallback split": (_flags("--fallback-split", "nosuch"), "unknown split strategy"),
    "unknown verify mode": (_flags("--verify", "maybe"), "argument --verify: invalid choice"),
    # --config
    "config: missing file": (lambda t: _argv(t, "--config", str(t / "no.toml")), "cannot read"),
    **config_cases(_toml),
    "config: wrong type": (_toml('min_size = "small"\n'), "min_size must be a finite number"),
    "config: unknown table": (_toml("[map]\njobs = 2\n"), "unknown setting 'map'"),
    # outputs
    "-o is the parameters file": (
        lambda t: [*_argv(t, out=None), "-o", str(t / "params.csv")],
        "is the input file",
    ),
    "-o is the parameters file via ./": (
        lambda t: [*_argv(t, out=None), "-o", f"{t}/./params.csv"],
        "is the input file",
    ),
    "-o is the parameters file via ..": (
        lambda t: [*_argv(t, out=None), "-o", f"{t}/out/../params.csv"],
        "is the input file",
    ),
    "-o is a symlink to the parameters": (_output(_symlink), "is the input file"),
    "-o is a hard link to the parameters": (_output(_hardlink), "is the input file"),
    "-o is the config file": (
        _output(lambda t: str(t / "good.toml"), "--config", "{t}/good.toml"),
        "(--config)",
    ),
    "-o is a directory": (_output(lambda t: str(t)), "is a directory, not a file"),
    "-o under a regular file": (_output(_under_a_file), "is not a directory"),
    "-o is a FIFO": (_output(make_fifo), "is not a regular file"),
    "-o where os.access lies (/proc)": (_output(_in_proc), "cannot write /proc/"),
}


def _fill(argv: list[str], t: Path) -> list[str]:
    return [a.replace("{t}", str(t)) for a in argv]


@pytest.mark.parametrize("case", list(CASES))
def test_bad_search_input_in_process(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    skip_unsupported(case)
    make, expected = CASES[case]
    t = _workspace(tmp_path)
    argv = _fill(make(t), t)
    assert_refused_in_process("search", argv, t, expected, capsys)


SUBPROCESS_CASES = [
    "binary file",
    "unclosed quote",
    "box: NaN",
    "config: binary file",
    "-o is a symlink to the parameters",
    "unknown verify mode",
]


@pytest.mark.parametrize("case", SUBPROCESS_CASES)
def test_bad_search_input_in_a_subprocess(case: str, tmp_path: Path) -> None:
    make, expected = CASES[case]
    t = _workspace(tmp_path)
    argv = _fill(make(t), t)
    assert_refused_in_subprocess("search", argv, t, expected)


def test_read_only_output_directory_is_refused_before_the_search(tmp_path: Path) -> None:
    prefix = unprivileged()
    t = _workspace(tmp_path)
    with read_only_directory(t / "locked") as locked:
        argv = [*_argv(t, out=None), "-o", str(locked / "result.json")]
        expected = f"-o: cannot write {locked / 'result.json'}"
        assert "Permission denied" in assert_refused_in_subprocess(
            "search", argv, t, expected, prefix
        )


def test_the_writability_check_tries_instead_of_asking_os_access() -> None:
    if not Path("/proc/self").is_dir():
        pytest.skip("no /proc file system")
    assert os.access("/proc", os.W_OK)  # permission bits say yes ...
    with pytest.raises(ConfigError, match=r"cannot write /proc/x\.json"):
        check_writable("/proc/x.json", "-o")  # ... but no file can be created there


def test_a_good_run_still_writes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The control: the workspace of the cases is valid input."""
    t = _workspace(tmp_path)
    assert main(["search", *_argv(t, "--config", str(t / "good.toml"))]) == 0
    assert (t / "out" / "result.json").read_text().startswith("{")
    assert sorted(p.name for p in (t / "out").iterdir()) == ["result.json"]
    assert (t / "params.csv").read_text() == GOOD


# --- the atomic writer: interrupts, kills and stale temporaries ---------------


def _hidden(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


def _content(data: bytes) -> Callable[[IO[bytes]], None]:
    def write(fh: IO[bytes]) -> None:
        fh.write(data)

    return write


def _interrupt(fh: IO[bytes]) -> None:
    fh.write(b"half")
    raise KeyboardInterrupt  # what SIGTERM raises in the command line


def test_an_interrupted_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "r.json"
    target.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt):
        write_atomically(target, _interrupt)
    assert target.read_bytes() == b"old" and _hidden(tmp_path) == []


def test_files_written_together_appear_together_or_not_at_all(tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.png"
    with pytest.raises(KeyboardInterrupt):
        write_together([(a, _content(b"A")), (b, _interrupt)])
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    assert write_together([(a, _content(b"A")), (b, _content(b""))]) == [a, b]
    assert a.read_bytes() == b"A" and b.read_bytes() == b""


def test_written_files_get_the_umask_permissions(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        path = write_atomically(tmp_path / "r.json", b"{}")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o640


def _dead_pid() -> int:
    code = "import os; print(os.getpid())"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(proc.stdout)


def test_stale_temporaries_of_a_killed_writer_are_removed_at_the_next_write(
    tmp_path: Path,
) -> None:
    """SIGKILL during a write leaves the temporary file; the next write removes it."""
    target = tmp_path / "r.json"
    code = (
        "import os, signal, sys\n"
        "from sosbox.cli.files import prepare\n"
        "prepare(sys.argv[1], lambda fh: os.kill(os.getpid(), signal.SIGKILL))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code, str(target)], check=False)
    assert proc.returncode == -signal.SIGKILL
    (left,) = _hidden(tmp_path)
    assert left.startswith(".r.json.") and left.endswith(".tmp")
    write_atomically(target, b"new")
    assert _hidden(tmp_path) == [] and target.read_bytes() == b"new"


def test_only_our_stale_temporaries_are_removed(tmp_path: Path) -> None:
    target = tmp_path / "r.json"
    with subprocess.Popen(["sleep", "30"]) as sleeper:
        live = tmp_path / f".r.json.{sleeper.pid}.0badc0de.tmp"
        old_live = tmp_path / f".r.json.{sleeper.pid}.0ddba11.tmp"
        dead = tmp_path / f".r.json.{_dead_pid()}.deadbeef.tmp"
        legacy_old = tmp_path / ".r.json.k2j4h5g6.tmp"
        others = [tmp_path / ".other.json.1.abcd.tmp", tmp_path / ".r.json.1.abcd.bak"]
        for p in [live, old_live, dead, legacy_old, *others]:
            p.write_bytes(b"x")
        past = time.time() - STALE_AFTER - 60
        for p in (old_live, legacy_old):
            os.utime(p, (past, past))
        removed = remove_stale_temporaries(target)
        sleeper.kill()
    assert sorted(removed) == sorted([old_live, dead, legacy_old])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in [live, *others])


def test_prepare_names_the_temporary_with_our_pid(tmp_path: Path) -> None:
    tmp = prepare(tmp_path / "r.json", lambda fh: None)
    assert re.fullmatch(rf"\.r\.json\.{os.getpid()}\.[0-9a-f]+\.tmp", tmp.name)
    tmp.unlink()
