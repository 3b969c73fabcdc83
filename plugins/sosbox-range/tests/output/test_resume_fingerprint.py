"""``--resume`` continues only a JSON Lines file of the same run: settings, data and model.

Every line carries a ``fingerprint``; a file written with another setting,
other measurements, another trajectory, another truth or another model is
refused (status 2, one line naming the difference, the workspace unchanged),
and a file of the same run is continued to the uninterrupted run's result.
Runs are in-process (:func:`sosbox.cli.main.main`); a "killed" run is one
that mapped beacon A only (``--beacon A``), as a run killed after A leaves.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import synthetic
from bad_input_support import assert_refused_in_process, run_in_process, snapshot
from cli_support import BEACONS_2D

import sosbox
import sosbox_range
from sosbox_range.output.fingerprint import canonical, digest
from sosbox_range.output.jsonl_stream import REQUIRED, read_stream

ROOT = Path(__file__).resolve().parents[4]
SCHEMA = json.loads((ROOT / "docs" / "schema" / "sosbox-range-map.schema.json").read_text())
#: The settings of every run here (with the model's flags, and a case's own).
BASE = ("--error-bound", "0.5", "--outliers", "0.1", "--min-size", "0.05")
MODELS = {"range": ("--model", "range"), "scale": ("--model", "scale")}
Flags = tuple[str, ...]


def _workspace(t: Path) -> Path:
    """Measurements (and variants), truth files, a trajectory, a calibration, configs."""
    pos = synthetic.circle(36)
    r = {b: synthetic.ranges(pos, x) for b, x in BEACONS_2D.items()}
    synthetic.write_measurements(t / "ranges.csv", pos, BEACONS_2D, r)
    nudged_a = {**r, "A": r["A"] + 0.001 * (r["A"] > 5)}
    synthetic.write_measurements(t / "ranges_a.csv", pos, BEACONS_2D, nudged_a)
    synthetic.write_measurements(t / "ranges_b.csv", pos, BEACONS_2D, {**r, "B": r["B"] * 1.001})
    synthetic.write_truth(t / "truth.csv", BEACONS_2D)
    moved = {**BEACONS_2D, "A": BEACONS_2D["A"] + 0.5}
    synthetic.write_truth(t / "truth_moved.csv", moved)
    rows = ["t,beacon_id,range"]  # ranges without robot positions: interpolated from a path
    for k in range(len(pos)):
        rows += [f"{k + 0.5},{b},{float(r[b][k])!r}" for b in BEACONS_2D]
    (t / "bare.csv").write_text("\n".join(rows) + "\n")
    loop = [*pos.tolist(), pos.tolist()[0]]  # a closed path: every range's time lies on it
    (t / "traj.csv").write_text(
        "t,x,y\n" + "".join(f"{k},{x!r},{y!r}\n" for k, (x, y) in enumerate(loop))
    )
    shifted = "".join(f"{k},{x + 0.01!r},{y!r}\n" for k, (x, y) in enumerate(loop))
    (t / "traj_shifted.csv").write_text("t,x,y\n" + shifted)
    (t / "cal.json").write_text(
        '{"format": "sosbox-range-calibration", "format_version": 1, '
        '"scale": {"lo": 0.9, "hi": 1.1}, "dim": 2}'
    )
    (t / "clarabel.toml").write_text("[backend_options.clarabel]\nmax_iter = 50\n")
    (t / "flat.toml").write_text("inner_boxes = false\n")
    (t / "explored.toml").write_text("record_explored = true\n[map]\njobs = 1\n")
    return t


def _argv(t: Path, flags: Flags, out: str = "r.jsonl") -> list[str]:
    """The measurements (ranges.csv, or a ``DATA=`` entry of ``flags``), BASE, flags, -o."""
    given = [f.replace("{t}", str(t)) for f in flags]
    data = [str(t / f[5:]) for f in given if f.startswith("DATA=")] or [str(t / "ranges.csv")]
    rest = [f for f in given if not f.startswith("DATA=")]
    return [data[-1], *BASE, *rest, "-o", str(t / out)]


def _map(t: Path, flags: Flags, capsys: pytest.CaptureFixture[str], out: str = "r.jsonl") -> None:
    quiet = [] if "-v" in flags else ["--quiet"]
    status, lines = run_in_process("map", [*_argv(t, flags, out), *quiet], capsys)
    assert status in (0, 1), lines


def _data(name: str) -> Flags:
    """Flags that map ``name`` of the workspace instead of ranges.csv."""
    return ("DATA=" + name,)


def _timeless(data: bytes) -> bytes:
    """A JSON Lines file with every ``elapsed`` set to 0 (the only member that varies)."""
    return re.sub(rb'"elapsed": [-+.e0-9]+', b'"elapsed": 0', data)


#: Case -> (flags of the killed run, flags of the resumed run, the refusal's text).
SETTINGS: dict[str, tuple[Flags, Flags, str]] = {
    "error bound": (
        ("--error-bound", "1"),
        (),
        "was written with --error-bound 1, this run has 0.5",
    ),
    "outlier fraction": (("--outliers", "0.2"), (), "with --outliers 0.2, this run has 0.1"),
    "outliers auto": ((), ("--outliers", "auto"), "with --outliers 0.1, this run has auto:1"),
    "outliers auto K": (
        ("--outliers", "auto:2"),
        ("--outliers", "auto"),
        "with --outliers auto:2, this run has auto:1",
    ),
    "min size": (("--min-size", "0.1"), (), "with --min-size 0.1, this run has 0.05"),
    "box": (("--box", "-20", "-20", "20", "20"), (), "with --box -20 -20 20 20, this run has none"),
    "backend": ((), ("--backend", "clarabel"), "with --backend auto, this run has clarabel"),
    "backend options": (
        ("--config", "{t}/clarabel.toml"),
        (),
        'with backend_options clarabel {"max_iter":50}, this run has none',
    ),
    "split": (("--split", "bisect-longest"), (), "with --split bisect-longest, this run has quad"),
    "fallback split": (
        ("--fallback-split", "none"),
        (),
        "--fallback-split none, this run has offset",
    ),
    "verify": (("--verify", "exact"), (), "with --verify exact, this run has margin"),
    "inner boxes": (("--config", "{t}/flat.toml"), (), "with inner_boxes off, this run has on"),
    "max boxes": (("--max-boxes", "100000"), (), "--max-boxes 100000, this run has 2000000"),
    "time budget": (("--time-budget", "600"), (), "with --time-budget 600, this run has none"),
    "on backend error": (
        ("--on-backend-error", "undecided"),
        (),
        "with --on-backend-error undecided, this run has stop",
    ),
    "leaves": (("--leaves",), (), "with --leaves on, this run has off"),
}
#: The same, for the range model only (the scale model searches the scale or has no baseline).
RANGE_ONLY: dict[str, tuple[Flags, Flags, str]] = {
    "method": (("--method", "trilat"), (), "with --method trilat, this run has sosbox"),
    "known scale": (("--scale", "1.01"), (), "with --scale 1.01, this run has none"),
    "model": ((), ("--model", "scale"), "with --model range, this run has scale"),
}
SCALE_ONLY: dict[str, tuple[Flags, Flags, str]] = {
    "scale interval": (
        ("--scale-interval", "0.9", "1.1"),
        (),
        "with --scale-interval 0.9 1.1, this run has 0.8 1.2",
    ),
    "calibration": (
        ("--calibration", "{t}/cal.json"),
        (),
        "--scale-interval 0.9 1.1, this run has",
    ),
    "scale resolution": (("--scale-resolution", "0.01"), (), "with --scale-resolution 0.01, this"),
    "model": ((), ("--model", "range"), "with --model scale, this run has range"),
}
#: Case -> (flags of the killed run, flags of the resumed run, the refusal's text).
DATA: dict[str, tuple[Flags, Flags, str]] = {
    "other ranges of A": (_data("ranges_a.csv"), (), "holds beacon 'A' mapped from other measure"),
    "other trajectory": (
        (*_data("bare.csv"), "--trajectory", "{t}/traj.csv"),
        (*_data("bare.csv"), "--trajectory", "{t}/traj_shifted.csv"),
        "holds beacon 'A' mapped from other measurements (its ranges or robot positions in",
    ),
    "truth added": ((), ("--truth", "{t}/truth.csv"), "with truth none for beacon 'A', this run"),
    "truth moved": (
        ("--truth", "{t}/truth.csv"),
        ("--truth", "{t}/truth_moved.csv"),
        "was written with truth 3.137 -2.281 for beacon 'A', this run has 3.637 -1.78100",
    ),
}


def _matrix() -> list[Any]:
    cases = [(m, name, case) for m in MODELS for name, case in {**SETTINGS, **DATA}.items()]
    cases += [("range", name, case) for name, case in RANGE_ONLY.items()]
    cases += [("scale", name, case) for name, case in SCALE_ONLY.items()]
    return [pytest.param(m, *case, id=f"{m}-{name}") for m, name, case in cases]


@pytest.mark.parametrize(("model", "killed", "resumed", "expected"), _matrix())
def test_resume_refuses_a_file_of_another_run_and_leaves_it_alone(
    model: str,
    killed: Flags,
    resumed: Flags,
    expected: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    t = _workspace(tmp_path)
    _map(t, (*MODELS[model], *killed, "--beacon", "A"), capsys)  # a case's --model comes last
    assert list(read_stream(t / "r.jsonl").beacons) == ["A"]
    argv = [*_argv(t, (*MODELS[model], *resumed)), "--resume"]
    assert_refused_in_process("map", argv, t, expected, capsys)


#: Case -> (flags of the killed run, flags of the resumed run and of the uninterrupted one).
SAME: dict[str, tuple[Flags, Flags]] = {
    "the same command": ((), ()),
    "jobs, verbosity": ((), ("--jobs", "2", "-v")),
    "executor, fail-fast, record_explored": (
        ("--jobs", "2"),
        ("--executor", "process", "--fail-fast", "--config", "{t}/explored.toml"),
    ),
    "measurements moved": ((), _data("copy/ranges.csv")),
    "B changed after A was written": ((), _data("ranges_b.csv")),
    "trajectory": (
        (*_data("bare.csv"), "--trajectory", "{t}/traj.csv"),
        (*_data("bare.csv"), "--trajectory", "{t}/traj.csv"),
    ),
    "truth": (("--truth", "{t}/truth.csv"), ("--truth", "{t}/truth.csv")),
}


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("case", SAME)
def test_resume_of_the_same_run_gives_the_uninterrupted_result(
    model: str, case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t = _workspace(tmp_path)
    (t / "copy").mkdir()
    shutil.copy(t / "ranges.csv", t / "copy" / "ranges.csv")
    killed, resumed = SAME[case]
    _map(t, (*MODELS[model], *killed, "--beacon", "A"), capsys)
    kept = (t / "r.jsonl").read_bytes()
    argv = [*_argv(t, (*MODELS[model], *resumed)), "--resume"]
    status, lines = run_in_process("map", argv, capsys)
    assert status in (0, 1), lines
    assert not [x for x in lines if x.startswith(("sosbox: warning", "sosbox: error"))], lines
    _map(t, (*MODELS[model], *resumed), capsys, out="full.jsonl")
    final, full = (t / "r.jsonl").read_bytes(), (t / "full.jsonl").read_bytes()
    assert final.startswith(kept)  # beacon A's line, byte for byte: not mapped again
    assert _timeless(final) == _timeless(full)
    assert [json.loads(x)["id"] for x in final.splitlines()] == list(BEACONS_2D)
    line = jsonschema.Draft202012Validator({"$ref": "#/$defs/jsonl_line", "$defs": SCHEMA["$defs"]})
    assert all(line.is_valid(json.loads(x)) for x in final.splitlines())


def _tamper(line: bytes) -> bytes:
    beacon = json.loads(line)
    beacon["fingerprint"]["settings"]["min_size"] = 1.0  # the hash no longer matches
    return json.dumps(beacon).encode() + b"\n"


def _unfingerprinted(line: bytes) -> bytes:
    beacon = json.loads(line)
    del beacon["fingerprint"]
    return json.dumps(beacon).encode() + b"\n"


def _failed(line: bytes) -> bytes:
    return line.replace(b'"status": "ok"', b'"status": "failed"')


#: Case -> how beacon B's line is spoilt, and the reason the warning gives.
SPOILT: dict[str, tuple[Callable[[bytes], bytes], str]] = {
    "a bare id": (lambda line: b'{"id": "B"}\n', "not a complete result: no 'method'"),
    "no status": (
        lambda line: line.replace(b'"status": "ok", ', b""),
        "not a complete result: no 'status'",
    ),
    "status failed": (_failed, "status failed: its search did not finish"),
    "no fingerprint": (_unfingerprinted, "no fingerprint"),
    "edited settings": (_tamper, "a fingerprint whose hash does not match its settings"),
}


@pytest.mark.parametrize("case", SPOILT)
def test_a_line_that_is_not_a_complete_result_is_not_kept(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t = _workspace(tmp_path)
    _map(t, ("--beacon", "A", "--beacon", "B"), capsys)
    a, b = (t / "r.jsonl").read_bytes().splitlines(keepends=True)
    spoil, reason = SPOILT[case]
    (t / "r.jsonl").write_bytes(a + spoil(b))
    status, lines = run_in_process("map", [*_argv(t, ()), "--resume", "--quiet"], capsys)
    assert status == 0 and len(lines) == 1, lines
    assert lines[0].startswith(f"sosbox: warning: --resume: {t / 'r.jsonl'}: not kept"), lines
    assert f"line 2 (beacon 'B'): {reason}" in lines[0], lines
    _map(t, (), capsys, out="full.jsonl")
    final = (t / "r.jsonl").read_bytes()
    assert final.startswith(a) and _timeless(final) == _timeless((t / "full.jsonl").read_bytes())


def test_a_file_without_any_fingerprint_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A complete file of an older version: nothing shows it matches, so it is not continued."""
    t = _workspace(tmp_path)
    _map(t, ("--beacon", "A", "--beacon", "B"), capsys)
    old = b"".join(_unfingerprinted(x) for x in (t / "r.jsonl").read_bytes().splitlines())
    (t / "r.jsonl").write_bytes(old)
    expected = f"--resume: {t / 'r.jsonl'} has no fingerprint (written by an older sosbox-range"
    assert_refused_in_process("map", [*_argv(t, ()), "--resume"], t, expected, capsys)


def test_another_software_version_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    t = _workspace(tmp_path)
    with monkeypatch.context() as patched:
        patched.setattr(sosbox_range, "__version__", "0.0.9")
        _map(t, ("--beacon", "A"), capsys)
    expected = f"written with sosbox-range 0.0.9, this run has {sosbox_range.__version__}"
    assert_refused_in_process("map", [*_argv(t, ()), "--resume"], t, expected, capsys)


def test_a_line_cut_by_a_kill_is_mapped_again(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t = _workspace(tmp_path)
    _map(t, (), capsys)
    full = (t / "r.jsonl").read_bytes()
    a, b, _ = full.splitlines(keepends=True)
    (t / "r.jsonl").write_bytes(a + b[: len(b) // 2])
    status, lines = run_in_process("map", [*_argv(t, ()), "--resume", "--quiet"], capsys)
    assert status == 0 and lines == []
    final = (t / "r.jsonl").read_bytes()
    assert final.startswith(a) and _timeless(final) == _timeless(full)


def test_the_fingerprint_holds_every_result_setting_and_nothing_else(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t = _workspace(tmp_path)
    _map(t, ("--truth", "{t}/truth.csv"), capsys)
    (t / "copy").mkdir()
    shutil.copy(t / "ranges.csv", t / "copy" / "ranges.csv")
    _map(
        t, (*_data("copy/ranges.csv"), "--jobs", "2", "--truth", "{t}/truth.csv"), capsys, "2.jsonl"
    )
    one = [json.loads(x) for x in (t / "r.jsonl").read_bytes().splitlines()]
    two = [json.loads(x) for x in (t / "2.jsonl").read_bytes().splitlines()]
    assert [b["fingerprint"] for b in one] == [b["fingerprint"] for b in two]  # paths, jobs: out
    settings = one[0]["fingerprint"]["settings"]
    assert set(settings) == {
        "backend",
        "backend_options",
        "split",
        "fallback_split",
        "min_size",
        "min_width",
        "verify",
        "max_boxes",
        "time_budget",
        "on_backend_error",
        "inner_boxes",
        "error_bound",
        "model",
        "scale",
        "scale_resolution",
        "box",
        "method",
        "method_options",
        "outliers",
        "leaves",
        "software",
    }  # fmt: skip (the default model, scale, has its interval and resolution)
    assert (settings["error_bound"], settings["outliers"], settings["min_size"]) == (0.5, 0.1, 0.05)
    assert settings["software"] == {
        "sosbox": sosbox.__version__,
        "sosbox-range": sosbox_range.__version__,
    }
    for b in one:
        member = b["fingerprint"]
        assert member["truth"] == BEACONS_2D[b["id"]].tolist()
        assert member["settings_sha256"] == hashlib.sha256(_json(settings)).hexdigest()
        assert member["measurements_sha256"] == _measurements_sha256(t / "ranges.csv", b["id"])


def _json(value: Any) -> bytes:
    return json.dumps(value, sort_keys=True, separators=(",", ":")).encode()


def _measurements_sha256(path: Path, beacon: str) -> str:
    """The hash of a beacon's measurements, computed from the CSV text alone."""
    rows = [line.split(",") for line in path.read_text().splitlines()[1:]]
    mine = [r for r in rows if r[1] == beacon]
    doc = {
        "positions": [[float(r[2]), float(r[3])] for r in mine],
        "ranges": [float(r[4]) for r in mine],
    }
    return hashlib.sha256(_json(doc)).hexdigest()


def test_canonical_json_is_sorted_compact_and_exact() -> None:
    value = {"b": [1.0, 0.1, 2], "a": {"y": None, "x": True}, "é": math.pi}
    assert (
        canonical(value)
        == b'{"a":{"x":true,"y":null},"b":[1.0,0.1,2],"\xc3\xa9":3.141592653589793}'
    )
    assert digest(value) == hashlib.sha256(canonical(value)).hexdigest()
    assert digest({"a": 1, "b": 2}) == digest({"b": 2, "a": 1})


def test_the_required_members_are_the_schemas() -> None:
    assert list(REQUIRED) == SCHEMA["$defs"]["beacon"]["required"]


def test_a_refused_resume_maps_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The refusal comes before any search: the file and the workspace are as they were."""
    t = _workspace(tmp_path)
    _map(t, ("--beacon", "A"), capsys)
    before = snapshot(t)
    status, lines = run_in_process(
        "map", [*_argv(t, ("--error-bound", "2")), "--resume", "-v"], capsys
    )
    assert status == 2 and lines == [
        f"sosbox: error: --resume: {t / 'r.jsonl'} was written with --error-bound 0.5, this run "
        "has 2; resume with the settings that wrote it, or write to another file"
    ]
    assert snapshot(t) == before
