"""``sosbox search``: a registered family from the shell, end to end in a subprocess.

Uses the test plugin's bilinear family ``(x - px)(y - py) = a`` (a cross term,
so the SDP path), found through its entry point.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

TRUTH = np.array([1.5, -2.0])
FAMILY = "testplugin-bilinear"
BOX = ["--box", "0", "0", "1", "1"]


def _run(*args: str | Path) -> subprocess.CompletedProcess[str]:
    script = Path(sys.executable).with_name("sosbox")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "sosbox.cli.main"]
    return subprocess.run(
        [*command, *map(str, args)], capture_output=True, text=True, timeout=120, check=False
    )


@pytest.fixture
def measurements(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    robots = rng.uniform(-5.0, 5.0, (12, 2))
    a = (TRUTH[0] - robots[:, 0]) * (TRUTH[1] - robots[:, 1])
    path = tmp_path / "bilinear.csv"
    rows = [
        f"{i},{float(a[i])!r},{float(robots[i, 0])!r},{float(robots[i, 1])!r}" for i in range(12)
    ]
    path.write_text("id,a,px,py\n" + "\n".join(rows) + "\n")  # any column order, extra columns
    return path


def test_search_finds_the_truth_and_writes_json(measurements: Path, tmp_path: Path) -> None:
    out = tmp_path / "res" / "result.json"
    run = _run(
        "search", "testplugin-bilinear", measurements, "--box", "-5", "-5", "5", "5",
        "--min-size", "1e-3", "-o", out,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    doc = json.loads(out.read_text())
    lo, hi = np.array(doc["best"]["lo"]), np.array(doc["best"]["hi"])
    assert np.all(lo <= TRUTH) and np.all(hi >= TRUTH)
    assert doc["best"]["size"] <= 2e-3
    assert doc["stop_reason"] == "exhausted" and doc["n_measurements"] == 12
    assert "best box: lo=" in run.stdout
    assert doc["best"]["kind"] == "resolved" and run.stderr == ""
    assert {c["kind"] for c in doc["clusters"]} <= {"resolved", "dead_end"}


def test_a_box_that_is_no_answer_does_not_look_like_success(
    measurements: Path, tmp_path: Path
) -> None:
    """A guard that stops early, and no consistent box: both say so and exit 1."""
    out = tmp_path / "r.json"
    run = _run("search", FAMILY, measurements, "--box", "-5", "-5", "5", "5",
               "--max-boxes", "5", "-o", out)  # fmt: skip
    assert run.returncode == 1
    doc = json.loads(out.read_text())
    assert doc["stop_reason"] == "max_boxes" and doc["best"]["kind"] == "unfinished"
    assert "best box (unfinished): lo=" in run.stdout
    assert run.stderr.startswith("sosbox: hint: a guard stopped the search")
    assert len(run.stderr.splitlines()) == 1 and "--max-boxes" in run.stderr
    # A box far from the truth: nothing is consistent.
    far = _run("search", FAMILY, measurements, "--box", "40", "40", "50", "50", "-o", out)
    assert far.returncode == 1, far.stderr
    assert json.loads(out.read_text())["best"] is None
    assert "no box is consistent" in far.stdout and far.stderr.startswith("sosbox: hint: no box")


def test_box_in_scientific_notation_and_a_bom(measurements: Path, tmp_path: Path) -> None:
    """Spreadsheet exports (a UTF-8 BOM) and bounds like -5e0 are accepted."""
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + measurements.read_bytes())
    out = tmp_path / "r.json"
    run = _run(
        "search",
        FAMILY,
        bom,
        "--box",
        "-5e0",
        "-5e0",
        "5e0",
        "5e0",
        "--min-size",
        "1e-2",
        "-o",
        out,
    )
    assert run.returncode == 0, run.stderr
    lo = np.array(json.loads(out.read_text())["best"]["lo"])
    assert np.all(lo <= TRUTH)


def test_config_file_then_flags(measurements: Path, tmp_path: Path) -> None:
    config = tmp_path / "c.toml"
    config.write_text('backend = "clarabel"\nmin_size = 0.1\nsplit = "bisect-longest"\n')
    out = tmp_path / "r.json"
    run = _run(
        "search", "testplugin-bilinear", measurements, "--box", "-5", "-5", "5", "5",
        "--config", config, "--min-size", "0.01", "--split", "quad", "-o", out,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    settings = json.loads(out.read_text())["settings"]
    assert settings["backend"] == "clarabel"  # from the file
    assert settings["min_size"] == 0.01 and settings["split"] == "quad"  # flags win


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["nosuch", "{m}", *BOX], "unknown constraint family 'nosuch'"),
        ([FAMILY, "{m}", "--box", "0", "0", "1"], "--box: 3 numbers given"),
        ([FAMILY, "{m}", "--box", "1", "0", "0", "1"], "--box: box is empty"),
        ([FAMILY, "{bad}", *BOX], "line 3: px 'x' is not a number"),
        ([FAMILY, "{nocol}", *BOX], "missing column a"),
        ([FAMILY, "{dup}", *BOX], "line 1: column px appears more than once"),
        ([FAMILY, "{m}", *BOX, "-o", "{tmp}"], "is a directory, not a file"),
        ([FAMILY, "{m}", *BOX, "--outliers", "2"], "--outliers"),
        ([FAMILY, "{m}", *BOX, "--backend", "x"], "unknown backend 'x'"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_and_status_2(
    measurements: Path, tmp_path: Path, args: list[str], expected: str
) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("px,py,a\n1,2,3\nx,2,3\n")
    nocol = tmp_path / "nocol.csv"
    nocol.write_text("px,py\n1,2\n")
    out = tmp_path / "never.json"
    dup = tmp_path / "dup.csv"
    dup.write_text("px,px,py,a\n1,1,2,3\n")
    filled = [a.format(m=measurements, bad=bad, nocol=nocol, dup=dup, tmp=tmp_path) for a in args]
    run = _run("search", *filled) if "-o" in args else _run("search", *filled, "-o", out)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], run.stderr
    assert not out.exists()


def test_search_is_listed_as_a_built_in_command() -> None:
    run = _run("plugins")
    row = next(
        line for line in run.stdout.splitlines() if line.split()[:2] == ["command", "search"]
    )
    assert "sosbox (built-in commands)" in row


def test_unicode_line_breaks_and_quoted_newlines_stay_in_their_field(
    measurements: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Only the csv module splits lines; line numbers count physical lines."""
    from sosbox.cli.main import main

    breaks = "\u2028\u2029\x85\x0b\x0c\x1c\x1d\x1e\u2028\u2029\x85\x0b"
    head, *rows = measurements.read_text().splitlines()
    text = f"{head},note\n" + "".join(
        f'{row},"{ch} and\na second line"\n' for row, ch in zip(rows, breaks, strict=True)
    )
    good = tmp_path / "notes.csv"
    good.write_text(text, encoding="utf-8")
    out = tmp_path / "r.json"
    # 20 boxes do not reach min size: written, exit 1 (unfinished)
    assert main(["search", FAMILY, str(good), *BOX, "--max-boxes", "20", "-o", str(out)]) == 1
    assert json.loads(out.read_text())["n_measurements"] == 12
    bad = tmp_path / "bad.csv"
    bad.write_text(text + "9,x,1,1,\n", encoding="utf-8")  # 12 rows of 2 lines each
    assert main(["search", FAMILY, str(bad), *BOX]) == 2
    assert f"{bad}, line 26: a 'x' is not a number" in capsys.readouterr().err
