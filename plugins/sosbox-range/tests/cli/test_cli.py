"""``sosbox map`` end to end, through a subprocess."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import synthetic
from cli_support import BEACONS_2D, Run

from sosbox_range.io.measurements import plaza1

PNG = b"\x89PNG\r\n\x1a\n"
Cli = Callable[..., Run]


def test_map_writes_the_json_contract_and_a_png(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, truth = data2d
    out, png = tmp_path / "out" / "r.json", tmp_path / "fig.png"
    exact = ("--model", "range", "--error-bound", "0", "--min-size", "0.01")
    run = sosbox_cli("map", ranges, "--truth", truth, "-o", out, "--plot", png, *exact)
    assert run.returncode == 0, run.stderr
    doc = json.loads(out.read_text())
    assert [b["id"] for b in doc["beacons"]] == list(BEACONS_2D)
    for b in doc["beacons"]:
        for key in (
            "box",
            "size",
            "estimate",
            "n_measurements",
            "outliers_tolerated",
            "leaves",
            "clusters",
            "contains_truth",
            "error",
            "stop_reason",
            "stats",
        ):
            assert key in b
        lo, hi = np.array(b["box"]["lo"]), np.array(b["box"]["hi"])
        truth_xy = BEACONS_2D[b["id"]]
        assert b["contains_truth"] and np.all((lo <= truth_xy) & (truth_xy <= hi))
        assert b["size"] == pytest.approx(float(np.prod(hi - lo)))
        np.testing.assert_allclose(b["estimate"], (lo + hi) / 2)
        assert b["error"] == pytest.approx(float(np.linalg.norm((lo + hi) / 2 - truth_xy)))
        assert b["n_measurements"] == 36 and b["outliers_tolerated"] == 0
        assert {"lo", "hi", "support"} <= set(b["clusters"][0])
    assert doc["settings"]["min_size"] == 0.01 and doc["settings"]["error_bound"] == 0.0
    assert set(doc["timing"]["per_beacon"]) == set(BEACONS_2D)
    assert doc["timing"]["total"] == pytest.approx(sum(doc["timing"]["per_beacon"].values()))
    _assert_png(png)
    assert "contains truth" in run.stdout and "yes" in run.stdout
    assert not list(tmp_path.rglob("*.tmp"))


def test_3d_measurements_and_side_view(sosbox_cli: Cli, tmp_path: Path) -> None:
    pos = synthetic.lawnmower(dim=3)
    beacons = {"z1": np.array([1.3, -2.2, 0.7])}
    ranges = synthetic.write_measurements(
        tmp_path / "r3.csv", pos, beacons, {"z1": synthetic.ranges(pos, beacons["z1"])}
    )
    truth = synthetic.write_truth(tmp_path / "t3.csv", beacons)
    out, png = tmp_path / "r3.json", tmp_path / "r3.png"
    run = sosbox_cli(
        "map", ranges, "--truth", truth, "--min-size", "0.001", "-o", out, "--plot", png, "--quiet"
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout == ""  # --quiet
    b = json.loads(out.read_text())["beacons"][0]
    assert len(b["box"]["lo"]) == 3 and b["contains_truth"]
    assert png.read_bytes()[:8] == PNG


def test_config_file_and_flag_precedence(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, _ = data2d
    cfg = tmp_path / "map.toml"
    cfg.write_text("min_size = 0.04\noutlier_fraction = 0.05\n[map]\nerror_bound = 0.5\njobs = 2\n")
    out = tmp_path / "c.json"
    run = sosbox_cli("map", ranges, "--config", cfg, "--outliers", "0.1", "-o", out, "--quiet")
    assert run.returncode == 0, run.stderr
    s = json.loads(out.read_text())["settings"]
    assert s["min_size"] == 0.04  # from the file
    assert s["outlier_fraction"] == 0.1  # the flag wins over the file
    assert s["error_bound"] == 0.5 and s["jobs"] == 2  # [map] section
    assert json.loads(out.read_text())["beacons"][0]["family"] == "range2d-scale"  # the default


def test_jobs_two_gives_the_same_json(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, _ = data2d
    docs = []
    for jobs in ("1", "2"):
        out = tmp_path / f"j{jobs}.json"
        assert sosbox_cli("map", ranges, "--jobs", jobs, "-o", out, "--quiet").returncode == 0
        doc = json.loads(out.read_text())
        for b in doc["beacons"]:
            b.pop("elapsed")
        docs.append(doc["beacons"])
    assert docs[0] == docs[1]


def _assert_png(path: Path) -> None:
    """A PNG that decodes to a non-trivial RGB(A) image."""
    from matplotlib.image import imread

    assert path.read_bytes()[:8] == PNG
    image = imread(path)
    assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 200
    assert image[..., :3].std() > 0.05  # not a blank canvas


def _write(tmp: Path, text: str, name: str = "bad.csv") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


GOOD_HEAD = "beacon_id,robot_x,robot_y,range\n"
GOOD_ROWS = "".join(f"a,{x},{y},5\n" for x, y in [(0, 0), (3, 1), (1, 4), (-2, 2)])

BAD_INPUTS: dict[str, tuple[Callable[[Path], list[str | Path]], str]] = {
    "missing column": (
        lambda t: [_write(t, "beacon_id,robot_x,range\na,1,2\n")],
        "missing column robot_y",
    ),
    "non-numeric": (
        lambda t: [_write(t, GOOD_HEAD + "a,1,zz,3\n")],
        "line 2: robot_y 'zz' is not a number",
    ),
    "nan": (lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS + "a,1,2,nan\n")], "line 6: range is 'nan'"),
    "infinite": (lambda t: [_write(t, GOOD_HEAD + "a,inf,2,3\n")], "robot_x is 'inf'"),
    "negative range": (lambda t: [_write(t, GOOD_HEAD + "a,1,2,-3\n")], "range -3 is negative"),
    "empty file": (lambda t: [_write(t, "")], "empty"),
    "header only": (lambda t: [_write(t, GOOD_HEAD)], "no measurements"),
    "unreadable path": (lambda t: [t / "nope.csv"], "no such file"),
    "directory": (lambda t: [t], "is a directory"),
    "mixed 2d/3d": (
        lambda t: [_write(t, "beacon_id,robot_x,robot_y,robot_z,range\na,1,2,3,4\na,1,2,,4\n")],
        "line 3: robot_z is empty",
    ),
    "empty beacon id": (lambda t: [_write(t, GOOD_HEAD + ",1,2,3\n")], "beacon_id is empty"),
    "too few measurements": (
        lambda t: [_write(t, GOOD_HEAD + "a,1,2,3\na,4,5,6\n")],
        "too few measurements",
    ),
    "beacon with no measurements": (
        lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--beacon", "q"],
        "'q' has no measurements",
    ),
    "truth beacon without measurements": (
        lambda t: [
            _write(t, GOOD_HEAD + GOOD_ROWS),
            "--truth",
            _write(t, "beacon_id,x,y\na,1,1\nz,2,2\n", "t.csv"),
        ],
        "'z' has no measurements",
    ),
    "inverted box": (
        lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--box", "0", "0", "-1", "5"],
        "--box: box is empty or inverted on axis 0",
    ),
    "empty box": (
        lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--box", "0", "0", "0", "5"],
        "--box",
    ),
    "box wrong length": (
        lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--box", "0", "0", "1"],
        "--box: needs 4",
    ),
    "box wrong dim": (
        lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--box", "0", "0", "0", "1", "1", "1"],
        "numbers given but",
    ),
    "unknown backend": (
        lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--backend", "nosuch"],
        "--backend: unknown backend 'nosuch'; available:",
    ),
    "unknown split": (
        lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--split", "nosuch"],
        "--split: unknown split",
    ),
    "bad outliers": (
        lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--outliers", "1.5"],
        "--outliers",
    ),
    "negative error bound": (
        lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--error-bound", "-1"],
        "--error-bound",
    ),
    "bad jobs": (lambda t: [_write(t, GOOD_HEAD + GOOD_ROWS), "--jobs", "-2"], "--jobs"),
    "repeated column": (
        lambda t: [_write(t, "beacon_id,robot_x,robot_y,range,range\na,0,0,1,2\n")],
        "line 1: column range appears more than once",
    ),
    "3D truth for 2D data": (
        lambda t: [
            _write(t, GOOD_HEAD + GOOD_ROWS),
            "--truth",
            _write(t, "beacon_id,x,y,z\na,1,1,1\n", "t.csv"),
        ],
        "the measurements are 2D but the truth file has a z column",
    ),
    "one robot position": (
        lambda t: [_write(t, GOOD_HEAD + "a,1,1,5\n" * 5)],
        "only 1 distinct robot position",
    ),
    "bad config key": (
        lambda t: [
            _write(t, GOOD_HEAD + GOOD_ROWS),
            "--config",
            _write(t, "[map]\nfoo = 1\n", "c.toml"),
        ],
        "unknown [map] option 'foo'",
    ),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS), ids=list(BAD_INPUTS))
def test_bad_input_is_one_line_exit_2_and_no_output(
    sosbox_cli: Cli, tmp_path: Path, case: str
) -> None:
    make, expected = BAD_INPUTS[case]
    args = make(tmp_path)
    out, png = tmp_path / "res" / "out.json", tmp_path / "res" / "out.png"
    run = sosbox_cli("map", *args, "-o", out, "--plot", png)
    assert run.returncode == 2, (run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert "Traceback" not in run.stderr
    assert expected in lines[0], lines[0]
    assert not out.exists() and not png.exists()
    assert not list(tmp_path.rglob("*.tmp"))


def test_file_and_line_are_named(sosbox_cli: Cli, tmp_path: Path) -> None:
    bad = _write(tmp_path, GOOD_HEAD + GOOD_ROWS + "a,1,2,x\n")
    run = sosbox_cli("map", bad)
    assert run.returncode == 2 and f"{bad}, line 6: range 'x' is not a number" in run.stderr


def test_plaza1_end_to_end(sosbox_cli: Cli, tmp_path: Path) -> None:
    """The README's main job (make demo): the scale model with a data-tuned budget."""
    d = plaza1()
    out, png = tmp_path / "plaza1.json", tmp_path / "plaza1.png"
    run = sosbox_cli(
        "map",
        d.ranges,
        "--truth",
        d.beacons,
        "--trajectory",
        d.trajectory,
        "--model",
        "scale",
        "--error-bound",
        "1",
        "--outliers",
        "auto",
        "--min-size",
        "0.01",
        "-o",
        out,
        "--plot",
        png,
    )
    assert run.returncode == 0, run.stderr
    doc = json.loads(out.read_text())
    assert sorted(b["id"] for b in doc["beacons"]) == ["0", "1", "5", "6"]
    assert sum(b["n_measurements"] for b in doc["beacons"]) == 3529
    for b in doc["beacons"]:
        assert b["stop_reason"] == "exhausted" and b["box"] is not None
        assert b["contains_truth"], (b["id"], b["box"])  # all four surveyed beacons
        assert b["size"] < 3.0 and b["error"] < 0.35, (b["id"], b["size"], b["error"])
        # Least squares of true distance against range gives 0.934 for every beacon.
        assert b["scale"]["lo"] < 0.934 < b["scale"]["hi"]
    _assert_png(png)


def test_plaza1_without_the_scale_is_contained_but_biased(sosbox_cli: Cli, tmp_path: Path) -> None:
    d = plaza1()
    out = tmp_path / "plaza1.json"
    run = sosbox_cli(
        "map", d.ranges, "--truth", d.beacons, "--model", "range", "--outliers", "0.2",
        "--error-bound", "4", "--min-size", "0.01", "-o", out, "--quiet",
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    for b in json.loads(out.read_text())["beacons"]:
        assert b["stop_reason"] == "exhausted" and b["contains_truth"], (b["id"], b["box"])
        assert b["error"] < 5.0  # biased by ranges that read about 7 % long, not lost


@pytest.mark.parametrize(
    ("flag", "target", "expected"),
    [
        ("-o", ".", "is a directory, not a file"),
        ("--plot", "fig.jpg", "must end in .png, .svg or .pdf"),
    ],
)
def test_unwritable_outputs_are_refused_before_the_search(
    sosbox_cli: Cli, tmp_path: Path, flag: str, target: str, expected: str
) -> None:
    data = _write(tmp_path, GOOD_HEAD + GOOD_ROWS, "ok.csv")
    run = sosbox_cli("map", data, flag, tmp_path / target, "--quiet")
    assert run.returncode == 2 and expected in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.csv"]


# --- CSV line handling, lost workers, interrupted runs, stale temporaries -----

LINE_BREAKS = "\u2028\u2029\x85\x0b\x0c\x1c\x1d\x1e"


def test_unicode_line_breaks_and_quoted_newlines_stay_in_their_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Only the csv module splits lines: U+2028 & co. and quoted newlines are field content."""
    from sosbox.cli.main import main

    robots = [(0, 0), (3, 1), (1, 4), (-2, 2), (4, 4), (2, -3), (-1, -1), (5, 0)]
    rows = "".join(
        f'a\u2028b,{x},{y},{float(np.hypot(x - 1, y - 1))!r},"note {ch}\nsecond line"\n'
        for ch, (x, y) in zip(LINE_BREAKS, robots, strict=True)
    )
    head = "beacon_id,robot_x,robot_y,range,note\n"
    data = _write(tmp_path, head + rows, "u.csv")
    out = tmp_path / "u.json"
    assert main(["map", str(data), "-o", str(out), "--quiet", "--min-size", "0.01"]) == 0
    (beacon,) = json.loads(out.read_text())["beacons"]
    assert beacon["id"] == "a\u2028b" and beacon["n_measurements"] == len(robots)
    assert beacon["status"] == "ok"
    bad = _write(tmp_path, head + rows + "a,1,x,1,\n", "v.csv")  # 8 rows of 2 lines each
    assert main(["map", str(bad)]) == 2
    assert f"{bad}, line 18: robot_y 'x' is not a number" in capsys.readouterr().err


def _fork_workers(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fork the built-in pool's workers from this process, so that a patch here reaches them."""
    import sosbox_range.parallel.workers as workers

    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("the patch reaches the worker processes through fork")
    monkeypatch.setattr(workers, "pool_context", lambda: multiprocessing.get_context("fork"))


def _oom_for(beacon_id: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the worker that maps ``beacon_id`` die as the out-of-memory killer would kill it."""
    import sosbox_range.mapping.batch as mapping

    _fork_workers(monkeypatch)
    real = mapping.map_checked

    def killed(beacon: Any, options: Any, truth: Any) -> Any:
        if beacon.id == beacon_id:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(beacon, options, truth)

    monkeypatch.setattr(mapping, "map_checked", killed)


def test_a_killed_worker_fails_its_beacon_and_keeps_the_others(
    data2d: tuple[Path, Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from sosbox.cli.main import main

    _oom_for("B", monkeypatch)
    ranges, truth = data2d
    out = tmp_path / "r.json"
    argv = ["map", str(ranges), "--truth", str(truth), "--jobs", "2", "--min-size", "0.1"]
    assert main([*argv, "-o", str(out), "--quiet"]) == 1  # written, but a beacon has no box
    beacons = json.loads(out.read_text())["beacons"]
    assert [b["id"] for b in beacons] == list(BEACONS_2D)  # file order, as with --jobs 1
    a, b, c = beacons
    assert a["status"] == c["status"] == "ok" and a["contains_truth"] and c["contains_truth"]
    assert b["status"] == "failed" and b["box"] is None and b["estimate"] is None
    assert "killed by SIGKILL (e.g. by the out-of-memory killer)" in b["message"]
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"sosbox: warning: beacon 'B' failed: {b['message']}",
        "sosbox: hint: 1 of 3 beacons have no resolved box; failed: beacon B: use fewer --jobs "
        "or a larger --min-size (a worker died, e.g. out of memory)",
    ]


def test_an_interrupt_stops_the_workers_at_once(data2d: tuple[Path, Path]) -> None:
    """SIGTERM/Ctrl-C (KeyboardInterrupt) does not wait for the running searches."""
    import sosbox_range.mapping.batch as mapping
    from sosbox_range.io.measurements import load_measurements

    real = mapping.map_checked

    def slow(beacon: Any, options: Any, truth: Any) -> Any:
        if beacon.id != "A":
            time.sleep(120)
        return real(beacon, options, truth)

    def interrupt(_: Any) -> None:
        raise KeyboardInterrupt

    data = load_measurements(data2d[0])
    started = time.monotonic()
    with pytest.MonkeyPatch.context() as mp:
        _fork_workers(mp)
        mp.setattr(mapping, "map_checked", slow)
        with pytest.raises(KeyboardInterrupt):
            mapping.map_beacons(data, jobs=3, on_result=interrupt, min_size=0.5)
    assert time.monotonic() - started < 60
    assert multiprocessing.active_children() == []


def test_a_rerun_removes_the_temporaries_of_a_killed_run(
    data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    from sosbox.cli.main import main

    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    dead = int(done.stdout)
    out, png = tmp_path / "res" / "r.json", tmp_path / "res" / "f.png"
    out.parent.mkdir()
    left = [out.parent / f".r.json.{dead}.0123abcd.tmp", out.parent / f".f.png.{dead}.89ef.tmp"]
    for p in left:
        p.write_bytes(b"partial")
    argv = ["map", str(data2d[0]), "--beacon", "A", "--min-size", "0.5", "--quiet"]
    assert main([*argv, "-o", str(out), "--plot", str(png)]) == 0
    assert sorted(p.name for p in out.parent.iterdir()) == ["f.png", "r.json"]


def test_with_fail_fast_a_worker_error_is_one_line_and_stops_the_other_workers(
    data2d: tuple[Path, Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import sosbox_range.mapping.batch as mapping
    from sosbox.cli.main import main
    from sosbox.errors import DataError

    _fork_workers(monkeypatch)

    def fails_or_hangs(beacon: Any, options: Any, truth: Any) -> Any:
        if beacon.id == "A":
            raise DataError(f"beacon {beacon.id!r}: broken")
        time.sleep(120)

    monkeypatch.setattr(mapping, "map_checked", fails_or_hangs)
    started = time.monotonic()
    out = tmp_path / "r.json"
    argv = ["map", str(data2d[0]), "--jobs", "3", "--fail-fast", "-o", str(out), "--quiet"]
    assert main(argv) == 2
    assert time.monotonic() - started < 60 and multiprocessing.active_children() == []
    assert capsys.readouterr().err.splitlines() == ["sosbox: error: beacon 'A': broken"]
    assert not out.exists()


def test_results_without_a_box_do_not_look_like_success(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Plaza1 with exact ranges and no outlier: every beacon empty, exit 1, a hint."""
    from sosbox.cli.main import main
    from sosbox_range.io.measurements import plaza1

    out = tmp_path / "r.json"
    exact = ["--model", "range", "--error-bound", "0", "--outliers", "0"]
    assert main(["map", str(plaza1().ranges), *exact, "-o", str(out), "--quiet"]) == 1
    beacons = json.loads(out.read_text())["beacons"]  # the results are still written
    assert [b["status"] for b in beacons] == ["empty"] * 4
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("sosbox: hint: 4 of 4 beacons have no resolved box")
    for flag in ("--error-bound", "--outliers auto", "--model scale"):
        assert flag in err[0]
    # Resolved beacons (ambiguous counts as resolved) exit 0 without a hint.
    ok = main(["map", str(plaza1().ranges), "--model", "scale", "--error-bound", "1",
               "--outliers", "auto", "--beacon", "0", "-o", str(out), "--quiet"])  # fmt: skip
    assert ok == 0 and capsys.readouterr().err == ""
