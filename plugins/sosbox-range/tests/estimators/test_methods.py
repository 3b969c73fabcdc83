"""``method=`` / ``--method``: every method reads the same data, writes the same result."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from cli_support import BEACONS_2D, Run

from sosbox.errors import ConfigError
from sosbox_range.io.measurements import load_measurements, load_truth
from sosbox_range.mapping.batch import map_beacons
from sosbox_range.mapping.options import METHODS, MapOptions
from sosbox_range.output.document import to_dict


@pytest.mark.parametrize("method", METHODS)
def test_api_methods_recover_noise_free_beacons(method: str, data2d: tuple[Path, Path]) -> None:
    ranges, truth_csv = data2d
    data, truth = load_measurements(ranges), load_truth(truth_csv)
    res = map_beacons(data, truth=truth, method=method, min_size=0.01)
    assert res.options.method == method
    for b in res.beacons:
        assert b.method == method and b.estimate is not None
        tol = {"occgrid": 0.5 * np.sqrt(2) / 2, "sosbox": 0.1}.get(method, 1e-6)
        assert b.error is not None and b.error <= tol + 1e-12
        if method == "sosbox":
            assert b.box is not None and b.contains_truth
        elif method == "occgrid":
            assert b.box is not None and b.size == pytest.approx(0.25)  # the winning cell
        else:
            assert b.box is None and b.contains_truth is None
    doc = to_dict(res)
    assert doc["settings"]["method"] == method
    for entry in doc["beacons"]:
        assert {"id", "method", "estimate", "box", "error"} <= set(entry)
        if method != "sosbox":
            assert entry["initial_box"] is None
    json.dumps(doc, allow_nan=False)


def test_robust_lm_starts_from_the_sosbox_box(data2d: tuple[Path, Path]) -> None:
    ranges, truth_csv = data2d
    res = map_beacons(load_measurements(ranges), truth=load_truth(truth_csv), method="robust-lm")
    for b in res.beacons:
        assert b.details["start"] == "sosbox box centre"
        assert b.details["start_box"] is not None
        assert b.error is not None and b.error < 1e-6


def test_method_options_reach_the_baseline(data2d: tuple[Path, Path]) -> None:
    ranges, _ = data2d
    data = load_measurements(ranges)
    res = map_beacons(data, method="occgrid", method_options={"cell": 0.2})
    assert all(b.size == pytest.approx(0.04) for b in res.beacons)
    start = [0.0, 0.0]
    one = map_beacons(data, method="robust-lm", method_options={"x0": start}, beacons=["A"])
    assert one.beacons[0].details["start"] == "given"


def test_unknown_method() -> None:
    with pytest.raises(ConfigError, match="unknown method 'nope'"):
        MapOptions(method="nope")


@pytest.mark.parametrize("method", ["trilat", "occgrid"])
def test_cli_method(
    method: str, sosbox_cli: Callable[..., Run], data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, truth = data2d
    out, png = tmp_path / "r.json", tmp_path / "r.png"
    flags = ("--method", method, "--model", "range", "-o", out, "--plot", png)
    run = sosbox_cli("map", ranges, "--truth", truth, *flags)
    assert run.returncode == 0, run.stderr
    doc = json.loads(out.read_text())
    assert doc["settings"]["method"] == method
    assert [b["id"] for b in doc["beacons"]] == list(BEACONS_2D)
    for b in doc["beacons"]:
        assert b["method"] == method
        assert np.linalg.norm(np.subtract(b["estimate"], BEACONS_2D[b["id"]])) < 0.5
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_cli_unknown_method(sosbox_cli: Callable[..., Run], data2d: tuple[Path, Path]) -> None:
    run = sosbox_cli("map", data2d[0], "--method", "nope")
    assert run.returncode == 2
    assert "--method: unknown method 'nope'" in run.stderr
    assert "Traceback" not in run.stderr
