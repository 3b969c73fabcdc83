"""``sosbox map --model scale``, ``--scale``, ``--calibration`` and ``--outliers auto[:K]``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import synthetic
from numpy.typing import NDArray

from sosbox.cli.main import main
from sosbox.core.box import Box
from sosbox.engine.result import LEAF_KINDS, SearchResult, SearchStats
from sosbox.plugin_api import Settings
from sosbox_range import BeaconData, MapOptions
from sosbox_range.mapping.budget import (
    auto_tolerated,
    first_pass_budgets,
    fraction_for,
    tuned_budget,
)
from sosbox_range.mapping.passes import position_clusters, with_model_resolution
from sosbox_range.mapping.search import search_beacon
from sosbox_range.mapping.status import status_of
from sosbox_range.models.range_models import BoundedError, ExactRange, ScaledRange

FloatArray = NDArray[np.float64]
SCALE = 0.93  # the ranges read 7 % long: d = s r
E = 0.5
BEACONS = {
    2: {"A": np.array([3.1, -2.3]), "B": np.array([-6.4, 4.9])},
    3: {"A": np.array([3.1, -2.3, 1.2]), "B": np.array([-6.4, 4.9, 0.7])},
}


def trajectory(dim: int, n: int = 40) -> FloatArray:
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    columns = [12 * np.cos(t), 10 * np.sin(2 * t)] + ([3 * np.sin(3 * t)] if dim == 3 else [])
    return np.column_stack(columns)


def scaled_ranges(pos: FloatArray, beacon: FloatArray, rng: np.random.Generator) -> FloatArray:
    """Ranges ``d / SCALE`` within ``0.9 E`` of the band, 10 % of them gross outliers."""
    d = synthetic.ranges(pos, beacon)
    r = (d + rng.uniform(-0.9 * E, 0.9 * E, d.shape)) / SCALE
    bad = rng.choice(len(r), len(r) // 10, replace=False)
    r[bad] = rng.uniform(0.0, 40.0, len(bad))
    return r


@pytest.fixture(params=[2, 3], ids=["2d", "3d"])
def scale_data(request: pytest.FixtureRequest, tmp_path: Path) -> tuple[int, Path, Path]:
    dim = request.param
    rng = np.random.default_rng(dim)
    pos = trajectory(dim)
    beacons = BEACONS[dim]
    r = {b: scaled_ranges(pos, x, rng) for b, x in beacons.items()}
    return (
        dim,
        synthetic.write_measurements(tmp_path / "ranges.csv", pos, beacons, r),
        synthetic.write_truth(tmp_path / "beacons.csv", beacons),
    )


def run_map(ranges: Path, out: Path, *flags: str) -> dict[str, Any]:
    """``sosbox map`` in-process; ``min_size`` 0.05 m^2 (2D) or 0.5 m^3 (3D: few leaves)."""
    min_size = "0.5" if "robot_z" in ranges.read_text().partition("\n")[0] else "0.05"
    argv = ["map", str(ranges), "--quiet", "-o", str(out), "--min-size", min_size, *flags]
    assert main(argv) == 0
    doc: dict[str, Any] = json.loads(out.read_text())
    return doc


def assert_truth_and_scale_kept(doc: dict[str, Any], dim: int) -> None:
    for b in doc["beacons"]:
        assert b["contains_truth"], b["id"]
        assert b["scale"]["lo"] <= SCALE <= b["scale"]["hi"]
        assert len(b["box"]["lo"]) == dim  # the position box, s is not in it
        assert b["size"] == pytest.approx(np.prod(np.subtract(b["box"]["hi"], b["box"]["lo"])))


@pytest.mark.parametrize("outliers", ["0.15", "auto"])
def test_scale_model_from_the_command_line(
    scale_data: tuple[int, Path, Path], tmp_path: Path, outliers: str
) -> None:
    dim, ranges, truth = scale_data
    doc = run_map(
        ranges,
        tmp_path / "r.json",
        *("--model", "scale", "--error-bound", str(E), "--outliers", outliers),
        *("--truth", str(truth)),
    )
    assert_truth_and_scale_kept(doc, dim)
    assert doc["settings"]["model"] == "scaled" and doc["settings"]["scale"] == [0.8, 1.2]
    assert doc["settings"]["scale_resolution"] == 0.002
    for b in doc["beacons"]:
        assert b["family"] == f"range{dim}d-scale"
        assert b["extras"]["s"][0] >= b["scale"]["lo"] and b["extras"]["s"][1] <= b["scale"]["hi"]
        if outliers == "auto":
            budget = b["budget"]
            assert budget["K"] == 1.0 and budget["c_lo"] <= 4  # 4 gross outliers of 40
            assert budget["c_lo"] <= budget["c_hi"]
            assert budget["tolerated"] == auto_tolerated(budget["c_hi"], 1.0)
            assert b["outliers_tolerated"] == budget["tolerated"]
        else:
            assert "budget" not in b and b["outliers_tolerated"] == 6


def test_the_table_shows_the_scale_interval(
    scale_data: tuple[int, Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    _, ranges, _ = scale_data
    argv = ["map", str(ranges), "--model", "scale", "--error-bound", str(E), "--outliers", "0.15"]
    assert main([*argv, "--min-size", "0.05"]) == 0
    table = capsys.readouterr().out
    assert "s interval" in table and table.count("[0.") >= 2


def test_jobs_2_gives_the_same_json_as_jobs_1(
    scale_data: tuple[int, Path, Path], tmp_path: Path
) -> None:
    _, ranges, truth = scale_data
    flags = ("--model", "scale", "--error-bound", str(E), "--outliers", "auto:2")
    docs = [
        run_map(ranges, tmp_path / f"j{j}.json", *flags, "--truth", str(truth), "--jobs", str(j))
        for j in (1, 2)
    ]
    for doc in docs:
        del doc["timing"], doc["settings"]["jobs"]
        for b in doc["beacons"]:
            del b["elapsed"]
    assert docs[0]["beacons"] == docs[1]["beacons"]
    assert docs[0]["settings"] == docs[1]["settings"]


def test_the_config_file_sets_the_model(scale_data: tuple[int, Path, Path], tmp_path: Path) -> None:
    dim, ranges, truth = scale_data
    config = tmp_path / "map.toml"
    config.write_text(
        "outlier_fraction = 0.15\n[map]\n"
        f'model = "scale"\nerror_bound = {E}\nscale_interval = [0.85, 1.05]\n'
        "scale_resolution = 0.005\n"
    )
    doc = run_map(ranges, tmp_path / "r.json", "--config", str(config), "--truth", str(truth))
    assert doc["settings"]["scale"] == [0.85, 1.05] and doc["settings"]["scale_resolution"] == 0.005
    assert_truth_and_scale_kept(doc, dim)
    for b in doc["beacons"]:
        assert b["scale"]["lo"] >= 0.85 and b["scale"]["hi"] <= 1.05
    flagged = run_map(
        ranges,
        tmp_path / "f.json",
        *("--config", str(config), "--scale-interval", "0.9", "1.0"),
    )
    assert flagged["settings"]["scale"] == [0.9, 1.0]  # the flag over the file


def test_a_known_scale_multiplies_the_ranges(
    scale_data: tuple[int, Path, Path], tmp_path: Path
) -> None:
    dim, ranges, truth = scale_data
    doc = run_map(
        ranges,
        tmp_path / "r.json",
        *("--scale", str(SCALE), "--error-bound", str(E), "--outliers", "0.15"),
        *("--truth", str(truth)),
    )
    assert doc["settings"]["range_scale"] == SCALE and "model" not in doc["settings"]
    for b in doc["beacons"]:
        assert b["family"] == f"range{dim}d-bounded" and b["contains_truth"]
        assert "scale" not in b


def test_the_calibration_file_confines_the_scale(
    scale_data: tuple[int, Path, Path], tmp_path: Path
) -> None:
    dim, ranges, truth = scale_data
    cal = tmp_path / "cal.json"
    cal.write_text(
        json.dumps(
            {
                "format": "sosbox-range-calibration",
                "format_version": 1,
                "scale": {"lo": 0.92, "hi": 0.94},
                "dim": dim,
            }
        )
    )
    doc = run_map(
        ranges,
        tmp_path / "r.json",
        *("--model", "scale", "--calibration", str(cal), "--error-bound", str(E)),
        *("--outliers", "0.15", "--truth", str(truth)),
    )
    assert doc["settings"]["scale"] == [0.92, 0.94]
    assert_truth_and_scale_kept(doc, dim)


def test_the_plot_draws_the_position_box(
    scale_data: tuple[int, Path, Path], tmp_path: Path
) -> None:
    _, ranges, truth = scale_data
    png = tmp_path / "fig.png"
    flags = ("--model", "scale", "--error-bound", str(E), "--outliers", "auto")
    run_map(ranges, tmp_path / "r.json", *flags, "--truth", str(truth), "--plot", str(png))
    assert png.read_bytes().startswith(b"\x89PNG")


# the model's resolution


def test_the_scale_model_supplies_its_resolution() -> None:
    assert ExactRange().min_width(2) is None and BoundedError(1.0).min_width(3) is None
    assert ScaledRange(1.0).min_width(2) == (None, None, 0.002)
    assert ScaledRange(1.0, scale_resolution=0.01).min_width(3) == (None, None, None, 0.01)
    settings = with_model_resolution(Settings(), ScaledRange(1.0), 2)
    assert settings.min_width == (None, None, 0.002)
    mine = Settings(min_width=(0.1, 0.1, 0.05))
    assert with_model_resolution(mine, ScaledRange(1.0), 2) is mine  # the user's wins


def test_min_size_is_the_position_area_and_scale_the_surviving_leaves() -> None:
    rng = np.random.default_rng(5)
    beacon = np.array([1.0, 2.0])
    pos = synthetic.circle(24)
    data = BeaconData("b", pos, scaled_ranges(pos, beacon, rng))
    opts = MapOptions.create(model=ScaledRange(E), min_size=0.05, outlier_fraction=0.15)
    res = search_beacon(data, opts, truth=beacon)
    assert res.search is not None and res.search.settings["min_width"] == [None, None, 0.002]
    resolved = res.search.leaf_kinds == 0
    widths = res.search.leaves_hi - res.search.leaves_lo
    assert np.all(np.prod(widths[resolved, :2], axis=1) <= 0.05)
    assert np.all(widths[resolved, 2] <= 0.002)
    assert res.scale == res.search.surviving_interval(2)
    assert res.scale is not None and res.scale[0] <= SCALE <= res.scale[1]


# the auto budget


@pytest.mark.parametrize("n", [4, 7, 10, 37, 100, 848, 10_007])
def test_fraction_for_gives_exactly_the_count(n: int) -> None:
    for count in {0, 1, n // 3, n // 2, n - 1}:
        assert Settings(outlier_fraction=fraction_for(count, n)).budget(n) == count


def test_auto_tolerated_is_c_min_plus_k_sqrt() -> None:
    assert auto_tolerated(0, 4.0) == 4
    assert auto_tolerated(24, 4.0) == 24 + 20
    assert auto_tolerated(3, 2.5) == 3 + 5
    assert auto_tolerated(8, 0.0) == 8


def test_first_pass_budgets_double_from_10_to_50_percent() -> None:
    assert first_pass_budgets(100, 2) == [10, 20, 40, 50]
    assert first_pass_budgets(8, 3) == [1, 2, 4]  # at most all but dim + 1
    assert first_pass_budgets(4, 3) == [0]


def test_the_auto_budget_on_a_constructed_case() -> None:
    """Ranges within 0.05 m from 20 positions, ``k`` of them 5 m too long: ``c_min = k``.

    With 20 well spread robots and exact ranges, a box around the truth
    certifies just the ``k`` wrong ranges inconsistent, and no point fits more.
    """
    beacon = np.array([0.7, -1.3])
    pos = synthetic.circle(20)
    for k in (0, 1, 3):
        r = synthetic.ranges(pos, beacon)
        r[:k] += 5.0
        opts = MapOptions.create(
            model=BoundedError(0.05), min_size=1e-3, box=((-3, -4), (3, 2)), auto_outliers=1.5
        )
        info, first = tuned_budget(BeaconData("b", pos, r), opts, opts.settings)
        # 10 % of 20, doubled while no point fits (k = 3 > 2)
        assert first.outliers_tolerated == (2 if k <= 2 else 4)
        assert info["c_lo"] == k and info["c_hi"] == k  # noise-free: a point witnesses k
        assert info["tolerated"] == k + math.ceil(1.5 * math.sqrt(k + 1))
        res = search_beacon(BeaconData("b", pos, r), opts, truth=beacon)
        assert res.outliers_tolerated == info["tolerated"] and res.budget == info
        assert res.contains_truth


def test_auto_with_all_ranges_wrong_stops_at_half_and_reports_no_budget() -> None:
    pos = synthetic.circle(12)
    rng = np.random.default_rng(0)
    r = rng.uniform(0.0, 30.0, 12)
    r[:] = np.where(np.arange(12) % 2 == 0, 0.5, 29.0)  # no point fits half of them
    opts = MapOptions.create(min_size=0.5, box=((-2, -2), (2, 2)), auto_outliers=4.0)
    res = search_beacon(BeaconData("b", pos, r), opts)
    assert res.budget is not None and res.budget["c_lo"] is None
    assert res.budget["tolerated"] is None and res.status == "empty"


# Plaza1: the quick check of the scale model's figures


def test_plaza1_one_beacon_with_auto_budget() -> None:
    from sosbox_range import load_measurements, load_truth, plaza1

    data = plaza1()
    beacon = load_measurements(data.ranges).select(["0"]).beacons[0]
    truth = load_truth(data.beacons)["0"]
    opts = MapOptions.create(model=ScaledRange(1.0), min_size=0.01, auto_outliers=1.0)
    res = search_beacon(beacon, opts, truth=truth)
    assert res.contains_truth and res.size is not None and res.size <= 2.5
    assert res.error is not None and res.error <= 0.3
    assert res.scale is not None and res.scale[0] <= 0.934 <= res.scale[1]


# --- clusters of the position projection ---------------------------------------------


def _ridge_result(lo_rows: list[list[float]], kinds: list[int]) -> SearchResult:
    """Leaves of ``0.1 x 0.1 x 0.002`` (x, y, s) boxes at the given lower corners."""
    lo = np.asarray(lo_rows, dtype=np.float64)
    hi = lo + np.array([0.1, 0.1, 0.002])
    return SearchResult(
        family="range2d-scale",
        initial_box=Box((-10.0, -10.0, 0.8), (10.0, 10.0, 1.2)),
        n_measurements=50,
        outliers_tolerated=5,
        leaves_lo=lo,
        leaves_hi=hi,
        leaf_outliers=np.arange(len(lo_rows), dtype=np.int64),
        leaf_kinds=np.asarray(kinds, dtype=np.int8),
        clusters=[],
        stop_reason="exhausted",
        stats=SearchStats(),
        settings={},
        elapsed=0.0,
    )


def test_leaves_beside_the_ridge_are_one_place_but_a_mirror_image_is_another() -> None:
    resolved = LEAF_KINDS.index("resolved")
    # Two leaves side by side in position at two scales (apart in x, y, s), a third
    # 0.05 m beside them (less than a leaf) at a third scale.
    near = _ridge_result([[0.0, 0.0, 0.93], [0.1, 0.0, 0.95], [0.25, 0.0, 0.91]], [resolved] * 3)
    clusters = position_clusters(near, 2)
    assert len(clusters) == 1
    (one,) = clusters
    assert one.leaves == (0, 1, 2) and one.outliers == 0
    assert one.lo == pytest.approx((0.0, 0.0, 0.91)) and one.hi == pytest.approx((0.35, 0.1, 0.952))
    assert status_of(near, clusters, 5, 50, 2)[0] == "ok"
    # The search's own clusters (in x, y, s) would have called it ambiguous.
    assert status_of(near, near.project([0, 1, 2]).clusters, 5, 50, 2)[0] == "ambiguous"
    # A leaf metres away is a second place.
    far = _ridge_result([[0.0, 0.0, 0.93], [0.1, 0.0, 0.95], [4.0, 3.0, 0.93]], [resolved] * 3)
    clusters = position_clusters(far, 2)
    assert [c.leaves for c in clusters] == [(0, 1), (2,)]
    status, message = status_of(far, clusters, 5, 50, 2)
    assert status == "ambiguous" and "2 separate clusters" in message


def test_the_first_pass_paves_uniformly_whatever_inner_boxes_says() -> None:
    """``c_min`` comes from leaves of one resolution: inside leaves would lower it."""
    beacon = np.array([0.7, -1.3])
    pos = synthetic.circle(30)
    rng = np.random.default_rng(3)
    r = synthetic.ranges(pos, beacon) + rng.uniform(-0.4, 0.4, 30)
    r[:4] += 6.0
    data = BeaconData("b", pos, r)
    infos = []
    for inner in (True, False):
        opts = MapOptions.create(
            model=BoundedError(0.5),
            min_size=1e-3,
            box=((-6, -6), (6, 6)),
            auto_outliers=4.0,
            settings=Settings(inner_boxes=inner),
        )
        info, first = tuned_budget(data, opts, opts.settings)
        assert first.leaf_kinds["inside"] == 0
        infos.append(info)
        final = search_beacon(data, opts, truth=beacon)
        assert final.contains_truth and final.budget == info
        assert (final.leaf_kinds["inside"] > 0) == inner
    assert infos[0] == infos[1]
