"""``sosbox locate``'s output formats, each against the JSON of the same (deterministic) run.

The run is :mod:`locate_run`'s: seven epochs, one without ranges (its box from
the tube), the last outside the true path's span.  Every format is written by
its own run; they must agree with the JSON run on everything but CPU times.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from locate_run import Files, run, without_cpu, write_files
from locate_sets import BEACONS

ROOT = Path(__file__).resolve().parents[4]
SCHEMA = json.loads((ROOT / "docs" / "schema" / "sosbox-range-locate.schema.json").read_text())


def _validator(ref: str | None = None) -> jsonschema.Draft202012Validator:
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    schema = SCHEMA if ref is None else {"$ref": ref, "$defs": SCHEMA["$defs"]}
    return jsonschema.Draft202012Validator(schema)


def _errors(validator: jsonschema.Draft202012Validator, value: Any) -> list[str]:
    return [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(value)][:5]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Files:
    return write_files(tmp_path_factory.mktemp("locate-formats"))


class Outputs:
    """The run written in each format by its own run, each run made when first asked for."""

    def __init__(self, files: Files) -> None:
        self._files = files
        self._paths: dict[str, Path] = {}

    def __getitem__(self, name: str) -> Path:
        if name not in self._paths:
            self._paths[name] = self._files.ranges.parent / f"loc.{name}"
            run(self._files.argv(self._paths[name]))
        return self._paths[name]


@pytest.fixture(scope="module")
def outputs(files: Files) -> Outputs:
    return Outputs(files)


@pytest.fixture(scope="module")
def doc(outputs: Outputs) -> dict[str, Any]:
    return dict(json.loads(outputs["json"].read_text()))


def test_the_json_matches_its_schema_and_holds_the_beacons(doc: dict[str, Any]) -> None:
    assert not _errors(_validator(), doc)
    assert {b["id"]: tuple(b["position"]) for b in doc["beacons"]} == BEACONS
    assert all(b["radius"] == 0.0 and b["box"] is None for b in doc["beacons"])
    statuses = [e["status"] for e in doc["epochs"]]
    assert len(statuses) == 7 and statuses[3] == "from_neighbours"  # the gap at 6 s
    assert doc["epochs"][3]["own_box"] is None and doc["epochs"][3]["box"] is not None
    assert doc["epochs"][-1]["truth"] is None  # after the true path's end
    v = _validator("#/$defs/epoch")
    assert not v.is_valid({**doc["epochs"][0], "status": "fine"})
    assert not v.is_valid({**doc["epochs"][0], "renamed": 1})


def _cell(text: str) -> Any:
    return None if text == "" else text


def test_csv_has_one_row_per_epoch_with_the_json_values(
    doc: dict[str, Any], outputs: Outputs
) -> None:
    text = outputs["csv"].read_text()
    rows = list(csv.reader(io.StringIO(text)))
    head = ["t", "status", "lo_x", "lo_y", "hi_x", "hi_y", "area", "estimate_x", "estimate_y"]
    head += ["n_ranges", "tolerated", "truth_x", "truth_y", "contains_truth", "error"]
    assert rows[0] == [*head, "assumption_violated"]
    assert len(rows) == 1 + len(doc["epochs"])
    for e, cells in zip(doc["epochs"], rows[1:], strict=True):
        got = dict(zip(rows[0], cells, strict=True))
        assert float(got["t"]) == e["t"] and got["status"] == e["status"]
        assert [float(got[k]) for k in ("lo_x", "lo_y")] == e["box"]["lo"]
        assert [float(got[k]) for k in ("hi_x", "hi_y")] == e["box"]["hi"]
        assert float(got["area"]) == e["area"]
        assert [float(got["estimate_x"]), float(got["estimate_y"])] == e["estimate"]
        assert int(got["n_ranges"]) == e["n_ranges"] and int(got["tolerated"]) == e["tolerated"]
        truth = [_cell(got["truth_x"]), _cell(got["truth_y"])]
        assert (None if truth[0] is None else [float(v) for v in truth]) == e["truth"]
        flag = {"true": True, "false": False, "": None}
        assert flag[got["contains_truth"]] == e["contains_truth"]
        assert flag[got["assumption_violated"]] == e["assumption_violated"]
        assert (None if got["error"] == "" else float(got["error"])) == e["error"]
    # text quoted, numbers not, a missing value an empty quoted cell (as sosbox map's CSV)
    last = text.splitlines()[-1]
    assert last.startswith(f'{doc["epochs"][-1]["t"]!r},"{doc["epochs"][-1]["status"]}",')
    assert last.endswith(',"","","","",""')


def test_csv_of_an_epoch_without_a_box_has_empty_cells(files: Files, tmp_path: Path) -> None:
    out = tmp_path / "loc.csv"
    run(files.argv(out, "--no-smooth", truth=False), status=1)  # the gap's epoch: no box
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert "truth_x" not in rows[0]
    gap = rows[3]
    assert gap["status"] == "too_few" and gap["n_ranges"] == "0"
    assert [gap[k] for k in ("lo_x", "hi_y", "area", "estimate_x")] == ["", "", "", ""]


def _ring(box: dict[str, list[float]]) -> list[list[float]]:
    (x0, y0), (x1, y1) = box["lo"], box["hi"]
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]


def test_geojson_polygons_are_the_boxes_and_the_lines_the_paths(
    doc: dict[str, Any], outputs: Outputs
) -> None:
    fc = json.loads(outputs["geojson"].read_text())
    assert fc["type"] == "FeatureCollection" and "crs" not in fc and fc["sosbox"]["crs"] is None
    parts: dict[str, list[dict[str, Any]]] = {}
    for f in fc["features"]:
        assert f["type"] == "Feature"
        parts.setdefault(f["properties"]["part"], []).append(f)
    assert sorted(parts) == ["beacon", "box", "estimate_path", "truth_path"]
    boxes = parts["box"]
    assert len(boxes) == len(doc["epochs"])
    for f, e in zip(boxes, doc["epochs"], strict=True):
        assert f["geometry"] == {"type": "Polygon", "coordinates": [_ring(e["box"])]}
        props = f["properties"]
        assert (props["t"], props["status"], props["area"]) == (e["t"], e["status"], e["area"])
        assert props["contains_truth"] == e["contains_truth"]
    (line,) = parts["estimate_path"]
    assert line["geometry"] == {
        "type": "LineString",
        "coordinates": [e["estimate"] for e in doc["epochs"]],
    }
    (truth,) = parts["truth_path"]
    expected = [e["truth"] for e in doc["epochs"] if e["truth"] is not None]
    assert truth["geometry"]["coordinates"] == expected and len(expected) == 6
    points = {f["properties"]["beacon_id"]: f["geometry"] for f in parts["beacon"]}
    assert points == {b: {"type": "Point", "coordinates": list(p)} for b, p in BEACONS.items()}


def test_geojson_declares_a_crs_and_no_box_is_a_null_geometry(files: Files, tmp_path: Path) -> None:
    out = tmp_path / "loc.geojson"
    run(files.argv(out, "--no-smooth", "--crs", "epsg:32633", truth=False), status=1)
    fc = json.loads(out.read_text())
    assert fc["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32633"
    assert fc["sosbox"]["crs"] == "EPSG:32633"
    gap = fc["features"][3]
    assert gap["properties"]["status"] == "too_few" and gap["geometry"] is None
    assert not any(f["properties"]["part"] == "truth_path" for f in fc["features"])


def test_geojson_of_mapped_beacons_has_their_boxes_and_centres(
    files: Files, tmp_path: Path
) -> None:
    """``--beacons`` a ``sosbox map`` result: each beacon a Point at its box's centre, with
    the half diagonal as its radius, and the box itself as a Polygon."""
    boxes = {b: ([x - 0.3, y - 0.4], [x + 0.3, y + 0.4]) for b, (x, y) in BEACONS.items()}
    mapped = tmp_path / "map.json"
    beacons = [
        {"id": b, "status": "ok", "box": {"lo": lo, "hi": hi}} for b, (lo, hi) in boxes.items()
    ]
    mapped.write_text(json.dumps({"format": "sosbox-range-map", "beacons": beacons}))
    out = tmp_path / "loc.geojson"
    argv = files.argv(out, truth=False)
    argv[argv.index("--beacons") + 1] = str(mapped)
    run(argv)
    features = json.loads(out.read_text())["features"]
    points = {
        f["properties"]["beacon_id"]: f for f in features if f["properties"]["part"] == "beacon"
    }
    polygons = {
        f["properties"]["beacon_id"]: f["geometry"]
        for f in features
        if f["properties"]["part"] == "beacon_box"
    }
    assert sorted(points) == sorted(polygons) == sorted(BEACONS)
    for b, (lo, hi) in boxes.items():
        centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2]
        assert points[b]["geometry"]["coordinates"] == pytest.approx(centre, abs=1e-12)
        assert points[b]["properties"]["radius"] == pytest.approx(0.5, rel=1e-9)  # 0.6 x 0.8
        assert points[b]["properties"]["radius"] >= 0.5
        assert polygons[b] == {"type": "Polygon", "coordinates": [_ring({"lo": lo, "hi": hi})]}


def test_jsonl_is_a_header_the_json_epochs_and_a_summary(
    doc: dict[str, Any], outputs: Outputs
) -> None:
    lines = [json.loads(line) for line in outputs["jsonl"].read_text().splitlines()]
    header, epochs, summary = lines[0], lines[1:-1], lines[-1]
    assert not _errors(_validator("#/$defs/jsonl_header"), header)
    for key in ("format", "format_version", "software", "units", "settings", "beacons"):
        assert header[key] == doc[key], key
    assert header["fingerprint"]["settings"]["error_bound"] == 0.2
    assert [without_cpu(e) for e in epochs] == [
        {"record": "epoch", **without_cpu(e)} for e in doc["epochs"]
    ]
    for e in epochs:
        assert not _errors(_validator("#/$defs/jsonl_epoch"), e)
    assert not _errors(_validator("#/$defs/jsonl_summary"), summary)
    assert summary["evaluation"] == doc["evaluation"]


def test_standard_output_holds_the_file_and_the_summary_goes_to_stderr(
    files: Files, outputs: Outputs, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [a for a in files.argv("-", "--format", "csv") if a != "--quiet"]
    printed = run(argv, capsys)
    assert printed.out == outputs["csv"].read_text()
    assert "7 epochs:" in printed.err and "against the truth" in printed.err


BAD = {
    "suffix naming no format": (["-o", "OUT/loc.png"], "-o OUT/loc.png: the suffix .png"),
    "no suffix": (["-o", "OUT/loc"], "a name without a suffix names no format"),
    "format against suffix": (["-o", "OUT/loc.json", "--format", "csv"], "names a json file"),
    "crs for csv": (["-o", "OUT/loc.csv", "--crs", "EPSG:32633"], "--crs applies to"),
    "resume of csv": (["-o", "OUT/loc.csv", "--resume"], "--resume continues a JSON Lines"),
    "resume to stdout": (["-o", "-", "--format", "jsonl", "--resume"], "--resume continues"),
    "plot suffix": (["-o", "OUT/loc.json", "--plot", "OUT/fig.gif"], "--plot: OUT/fig.gif"),
    "output is an input": (["-o", "RANGES"], "is the input file"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_output_flag_is_one_line_status_2_and_nothing_written(
    case: str, files: Files, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    flags, needle = BAD[case]
    flags = [str(files.ranges) if a == "RANGES" else a.replace("OUT", str(tmp_path)) for a in flags]
    argv = files.argv("unused.json")
    at = argv.index("-o")
    before = files.ranges.read_bytes()
    run([*argv[:at], *argv[at + 2 :], *flags], status=2)
    printed = capsys.readouterr()
    lines = printed.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sosbox: error: "), lines
    assert needle.replace("OUT", str(tmp_path)) in lines[0]
    assert printed.out == "" and list(tmp_path.iterdir()) == []
    assert files.ranges.read_bytes() == before


def test_the_reference_shows_the_help_sosbox_locate_prints(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import argparse

    from sosbox.cli.main import build_parser

    monkeypatch.setenv("COLUMNS", "80")  # argparse wraps to the terminal's width
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    printed = sub.choices["locate"].format_help()
    reference = (ROOT / "docs" / "reference.md").read_text()
    after = reference.split("Options, from `sosbox locate --help`:", 1)[1]
    assert after.split("```text\n", 1)[1].split("```\n", 1)[0] == printed
