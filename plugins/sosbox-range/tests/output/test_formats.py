"""Output formats of ``sosbox map``: JSON content and schema, CSV, GeoJSON, ``-o -``."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
import synthetic
from cli_support import BEACONS_2D, Run

import sosbox
import sosbox_range
from sosbox.errors import ConfigError
from sosbox_range.io.measurements import plaza1
from sosbox_range.output.formats import check_crs, choose_format

Cli = Callable[..., Run]
ROOT = Path(__file__).resolve().parents[4]
SCHEMA = json.loads((ROOT / "docs" / "schema" / "sosbox-range-map.schema.json").read_text())
PLAZA = (
    "--model",
    "range",
    "--error-bound",
    "4",
    "--outliers",
    "0.2",
    "--min-size",
    "1",
    "--quiet",
)


def _validator(ref: str | None = None) -> jsonschema.Draft202012Validator:
    schema = SCHEMA if ref is None else {"$ref": ref, "$defs": SCHEMA["$defs"]}
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    return jsonschema.Draft202012Validator(schema)


def _check(doc: dict[str, Any]) -> None:
    errors = sorted(_validator().iter_errors(doc), key=str)
    assert not errors, "\n".join(f"{list(e.absolute_path)}: {e.message}" for e in errors[:5])


def _map(cli: Cli, *args: object) -> Run:
    run = cli("map", *args)
    assert run.returncode in (0, 1), run.stderr
    return run


@pytest.fixture(scope="module")
def plaza_json(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Plaza1 with truth and --leaves, as JSON."""
    from cli_support import run_sosbox

    out = tmp_path_factory.mktemp("plaza") / "r.json"
    data = plaza1()
    run = run_sosbox("map", data.ranges, "--truth", data.beacons, *PLAZA, "--leaves", "-o", out)
    assert run.returncode == 0, run.stderr
    return dict(json.loads(out.read_text()))


def test_json_carries_versions_units_and_settings(plaza_json: dict[str, Any]) -> None:
    assert plaza_json["software"] == {
        "sosbox": sosbox.__version__,
        "sosbox-range": sosbox_range.__version__,
    }
    assert plaza_json["units"] == {"length": "m", "size": "m^2", "time": "s"}
    settings = plaza_json["settings"]
    assert settings["error_bound"] == 4 and settings["outlier_fraction"] == 0.2
    assert settings["min_size"] == 1 and settings["dim"] == 2
    _check(plaza_json)


def _inside(leaf: dict[str, Any], cluster: dict[str, Any]) -> bool:
    return bool(
        np.all(np.greater_equal(leaf["lo"], cluster["lo"]))
        and np.all(np.less_equal(leaf["hi"], cluster["hi"]))
    )


def test_leaves_are_written_and_cluster_kinds_agree_with_them(plaza_json: dict[str, Any]) -> None:
    kinds_seen = set()
    for b in plaza_json["beacons"]:
        leaves = b["leaf_boxes"]
        assert len(leaves) == b["leaves"] > 0
        counts = {k: sum(leaf["kind"] == k for leaf in leaves) for k in b["leaf_kinds"]}
        assert counts == b["leaf_kinds"]
        truth = np.array(b["truth"])
        assert any(
            np.all(np.array(leaf["lo"]) <= truth) and np.all(truth <= np.array(leaf["hi"]))
            for leaf in leaves
            if leaf["kind"] != "dead_end"
        )  # sound: the true position is in a surviving leaf
        for c in b["clusters"]:
            inside = [leaf["kind"] for leaf in leaves if _inside(leaf, c)]
            if c["kind"] == "resolved":
                assert {"resolved", "inside"} & set(inside)
            else:
                assert inside.count(c["kind"]) >= c["support"]
            kinds_seen.add(c["kind"])
        # A second path: the status counts the clusters with a settled leaf on its own.
        assert b["status"] == "ok"
        assert [c["kind"] for c in b["clusters"]].count("resolved") == 1
        assert b["clusters"][0]["kind"] == "resolved"
    assert kinds_seen == {"resolved", "dead_end"}


def test_an_unfinished_search_has_unfinished_clusters(sosbox_cli: Cli, tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    flags = (
        "--model",
        "range",
        "--error-bound",
        "4",
        "--outliers",
        "0.2",
        "--max-boxes",
        "3",
        "--min-size",
        "1e-4",
    )
    run = sosbox_cli("map", plaza1().ranges, *flags, "-o", out)
    assert run.returncode == 1
    doc = json.loads(out.read_text())
    _check(doc)
    for b in doc["beacons"]:
        assert b["status"] == "unfinished"
        assert "unfinished" in {c["kind"] for c in b["clusters"]}


@pytest.mark.parametrize(
    "extra",
    [
        ("--method", "trilat"),
        ("--model", "scale", "--error-bound", "1", "--outliers", "auto", "--min-size", "0.05"),
        ("--box", "100", "100", "110", "110"),  # far from every beacon: empty, null boxes
    ],
    ids=["baseline", "scale-auto", "empty"],
)
def test_json_of_other_methods_and_models_matches_the_schema(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path, extra: tuple[str, ...]
) -> None:
    ranges, truth = data2d
    out = tmp_path / "r.json"
    _map(sosbox_cli, ranges, "--truth", truth, *extra, "-o", out, "--quiet")
    doc = json.loads(out.read_text())
    _check(doc)
    if "--box" in extra:
        assert {(b["status"], b["box"], b["size"]) for b in doc["beacons"]} == {
            ("empty", None, None)
        }


def test_3d_json_and_jsonl_lines_match_the_schema(sosbox_cli: Cli, tmp_path: Path) -> None:
    beacons = {"P": np.array([1.5, -2.25, 0.75])}
    pos = synthetic.circle(30, dim=3)
    ranges = synthetic.write_measurements(
        tmp_path / "r3.csv", pos, beacons, {"P": synthetic.ranges(pos, beacons["P"])}
    )
    js, jl = tmp_path / "r.json", tmp_path / "r.jsonl"
    _map(sosbox_cli, ranges, "--min-size", "0.5", "-o", js, "--quiet")
    _map(sosbox_cli, ranges, "--min-size", "0.5", "-o", jl, "--quiet", "--leaves")
    doc = json.loads(js.read_text())
    assert doc["units"]["size"] == "m^3"
    _check(doc)
    line = _validator("#/$defs/jsonl_line")
    for text in jl.read_text().splitlines():
        assert not list(line.iter_errors(json.loads(text)))
        assert not line.is_valid({k: v for k, v in json.loads(text).items() if k != "fingerprint"})


def test_the_schema_rejects_what_the_format_does_not_allow(plaza_json: dict[str, Any]) -> None:
    v, line = _validator(), _validator("#/$defs/beacon")
    beacon = plaza_json["beacons"][0]
    assert not v.is_valid({k: x for k, x in plaza_json.items() if k != "software"})
    assert not line.is_valid({**beacon, "status": "fine"})
    assert not line.is_valid({**beacon, "renamed": 1})
    assert not line.is_valid({**beacon, "clusters": [{**beacon["clusters"][0], "kind": "best"}]})
    for status in ("ok", "ambiguous", "empty", "dead_end", "unfinished", "failed", "error"):
        assert line.is_valid({**beacon, "status": status})


def _csv_rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def _num(cell: str) -> float | None:
    return None if cell == "" else float(cell)


def test_csv_has_one_row_per_beacon_with_the_json_values(
    plaza_json: dict[str, Any], sosbox_cli: Cli, tmp_path: Path
) -> None:
    out = tmp_path / "r.csv"  # the suffix picks the format
    data = plaza1()
    _map(sosbox_cli, data.ranges, "--truth", data.beacons, *PLAZA, "-o", out)
    rows = _csv_rows(out.read_text())
    assert list(rows[0]) == [
        "id", "method", "status", "lo_x", "lo_y", "hi_x", "hi_y", "size",
        "centre_x", "centre_y", "estimate_x", "estimate_y", "n_measurements",
        "outliers_tolerated", "outliers",
        "leaves", "clusters", "elapsed", "truth_x", "truth_y", "error", "contains_truth",
        "message",
    ]  # fmt: skip
    assert [r["id"] for r in rows] == [b["id"] for b in plaza_json["beacons"]]
    for r, b in zip(rows, plaza_json["beacons"], strict=True):
        assert [_num(r["lo_x"]), _num(r["lo_y"])] == b["box"]["lo"]  # every digit kept
        assert [_num(r["hi_x"]), _num(r["hi_y"])] == b["box"]["hi"]
        assert [_num(r["centre_x"]), _num(r["centre_y"])] == (b.get("centre") or b["estimate"])
        assert [_num(r["estimate_x"]), _num(r["estimate_y"])] == b["estimate"]
        assert _num(r["size"]) == b["size"] and _num(r["error"]) == b["error"]
        assert [_num(r["truth_x"]), _num(r["truth_y"])] == b["truth"]
        assert int(r["n_measurements"]) == b["n_measurements"]
        assert int(r["outliers_tolerated"]) == b["outliers_tolerated"]
        assert int(r["leaves"]) == b["leaves"] and int(r["clusters"]) == len(b["clusters"])
        assert r["status"] == b["status"] and r["contains_truth"] == "true"


def test_csv_of_3d_and_of_empty_beacons(sosbox_cli: Cli, tmp_path: Path) -> None:
    beacons = {"P": np.array([1.5, -2.25, 0.75])}
    pos = synthetic.circle(30, dim=3)
    ranges = synthetic.write_measurements(
        tmp_path / "r3.csv", pos, beacons, {"P": synthetic.ranges(pos, beacons["P"])}
    )
    run = _map(sosbox_cli, ranges, "--min-size", "0.5", "-o", "-", "--format", "csv")
    (row,) = _csv_rows(run.stdout)
    assert {"lo_z", "hi_z", "centre_z"} <= set(row) and "truth_x" not in row
    lo = np.array([float(row[f"lo_{a}"]) for a in "xyz"])
    hi = np.array([float(row[f"hi_{a}"]) for a in "xyz"])
    assert np.all(lo <= beacons["P"]) and np.all(beacons["P"] <= hi)
    assert float(row["size"]) == pytest.approx(float(np.prod(hi - lo)))
    far = ("--box", "50", "50", "50", "60", "60", "60")  # no beacon there: empty
    empty = _map(sosbox_cli, ranges, *far, "-o", "-", "--format", "csv")
    (row,) = _csv_rows(empty.stdout)
    assert row["status"] == "empty" and row["lo_x"] == row["size"] == row["centre_z"] == ""


def _signed_area(ring: list[list[float]]) -> float:
    x, y = np.array(ring).T
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def test_geojson_has_a_box_polygon_and_a_centre_per_beacon(
    plaza_json: dict[str, Any], sosbox_cli: Cli, tmp_path: Path
) -> None:
    out = tmp_path / "r.geojson"
    data = plaza1()
    _map(sosbox_cli, data.ranges, "--truth", data.beacons, *PLAZA, "-o", out, "--crs", "epsg:32617")
    fc = json.loads(out.read_text())
    assert fc["type"] == "FeatureCollection"
    assert fc["crs"] == {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32617"}}
    assert fc["sosbox"]["crs"] == "EPSG:32617" and fc["sosbox"]["units"]["length"] == "m"
    features = fc["features"]
    assert len(features) == 2 * len(plaza_json["beacons"])
    for b, box, centre in zip(plaza_json["beacons"], features[::2], features[1::2], strict=True):
        (lo_x, lo_y), (hi_x, hi_y) = b["box"]["lo"], b["box"]["hi"]
        ring = box["geometry"]["coordinates"][0]
        assert box["geometry"]["type"] == "Polygon" and ring[0] == ring[-1]
        assert sorted(map(tuple, ring[:4])) == sorted(
            [(lo_x, lo_y), (lo_x, hi_y), (hi_x, lo_y), (hi_x, hi_y)]
        )
        assert _signed_area(ring) == pytest.approx(b["size"])  # counter-clockwise, RFC 7946
        assert centre["geometry"] == {"type": "Point", "coordinates": b["estimate"]}
        for f, part in ((box, "box"), (centre, "centre")):
            assert f["type"] == "Feature" and f["properties"]["part"] == part
            props = f["properties"]
            assert props["beacon_id"] == b["id"] and props["status"] == b["status"]
            assert props["size"] == b["size"] and props["error"] == b["error"]


def test_geojson_without_crs_declares_none(sosbox_cli: Cli, data2d: tuple[Path, Path]) -> None:
    ranges, _ = data2d
    run = _map(sosbox_cli, ranges, "--min-size", "0.1", "-o", "-", "--format", "geojson")
    fc = json.loads(run.stdout)
    assert "crs" not in fc and fc["sosbox"]["crs"] is None
    assert [f["id"] for f in fc["features"]] == [
        f"{b}/{p}" for b in BEACONS_2D for p in ("box", "centre")
    ]


def test_json_to_standard_output_equals_the_file_and_writes_no_file(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, _ = data2d
    out = tmp_path / "r.json"
    _map(sosbox_cli, ranges, "--min-size", "0.1", "-o", out)
    run = sosbox_cli("map", ranges, "--min-size", "0.1", "-o", "-", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert not (tmp_path / "-").exists()
    a, b = json.loads(out.read_text()), json.loads(run.stdout)
    for doc in (a, b):
        doc.pop("timing")
        for beacon in doc["beacons"]:
            beacon.pop("elapsed")
    assert a == b
    assert "beacon  box lo" in run.stderr  # the table goes to stderr
    quiet = sosbox_cli("map", ranges, "--min-size", "0.1", "-o", "-", "--quiet")
    assert quiet.stderr == "" and json.loads(quiet.stdout)["format"] == "sosbox-range-map"


@pytest.mark.parametrize(
    ("fmt", "output", "chosen"),
    [
        (None, "r.json", "json"),
        (None, "r.jsonl", "jsonl"),
        (None, "R.CSV", "csv"),
        (None, "r.geojson", "geojson"),
        (None, "r.out", "json"),
        (None, "-", "json"),
        ("csv", "-", "csv"),
        ("jsonl", "r.txt", "jsonl"),
    ],
)
def test_format_by_flag_or_suffix(fmt: str | None, output: str, chosen: str) -> None:
    assert choose_format(fmt, output) == chosen


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--format", "csv"], "--format csv: no output; add -o FILE (or -o - for standard output)"),
        (["--format", "csv", "-o", "r.json"], "-o r.json names a json file"),
        (["-o", "r.json", "--crs", "EPSG:4326"], "--crs applies to --format geojson only"),
        (["-o", "r.geojson", "--crs", "WGS84"], "'WGS84' is not of the form EPSG:CODE"),
        (["-o", "r.csv", "--leaves"], "--leaves: leaves are written in json and jsonl only"),
    ],
)
def test_contradicting_output_flags_are_refused_before_any_work(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path, flags: list[str], message: str
) -> None:
    ranges, _ = data2d
    run = sosbox_cli("map", ranges, *flags, cwd=tmp_path)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.count("\n") == 1 and message in run.stderr, run.stderr
    assert {p.name for p in tmp_path.iterdir()} == {"ranges.csv", "beacons.csv"}


def test_crs_forms() -> None:
    assert check_crs(" epsg:32633 ", "geojson") == "EPSG:32633"
    assert check_crs(None, "csv") is None
    for bad in ("EPSG:", "EPSG:0", "EPSG:12345678", "EPSG:4326:1", "urn:ogc:def:crs:EPSG::4326"):
        with pytest.raises(ConfigError):
            check_crs(bad, "geojson")


def test_a_failed_run_keeps_an_existing_csv(
    sosbox_cli: Cli, data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, _ = data2d
    out = tmp_path / "r.csv"
    out.write_text("old\n")
    run = sosbox_cli("map", ranges, "-o", out, "--box", "1", "2", "3")
    assert run.returncode == 2 and out.read_text() == "old\n"


def test_geojson_of_3d_data_has_footprints_with_heights(sosbox_cli: Cli, tmp_path: Path) -> None:
    beacons = {"P": np.array([1.5, -2.25, 0.75])}
    pos = synthetic.circle(30, dim=3)
    ranges = synthetic.write_measurements(
        tmp_path / "r3.csv", pos, beacons, {"P": synthetic.ranges(pos, beacons["P"])}
    )
    js = tmp_path / "r.json"
    _map(sosbox_cli, ranges, "--min-size", "0.5", "-o", js, "--quiet")
    (b,) = json.loads(js.read_text())["beacons"]
    run = _map(sosbox_cli, ranges, "--min-size", "0.5", "-o", "-", "--format", "geojson")
    box, centre = json.loads(run.stdout)["features"]
    assert box["properties"]["z_lo"] == b["box"]["lo"][2]
    assert box["properties"]["z_hi"] == b["box"]["hi"][2]
    assert _signed_area(box["geometry"]["coordinates"][0]) == pytest.approx(
        b["size"] / (b["box"]["hi"][2] - b["box"]["lo"][2])
    )
    assert centre["geometry"]["coordinates"] == b["estimate"] and len(b["estimate"]) == 3
