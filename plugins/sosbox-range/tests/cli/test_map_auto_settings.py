"""``sosbox map --error-bound auto``: the data choose the band, resolution and budget, and say so.

The expectations are independent of the choice: the data are noise-free
(so the truth violates no range) or carry a known number of gross outliers,
and the result must hold the true beacon, fit a point near it, and report
every value it chose with the guarantee that depends on it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import synthetic
from cli_support import BEACONS_2D, Run

from sosbox.plugin_api import ConfigError, Settings
from sosbox_range.cli.map_defaults import data_choices, number_or_auto
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.choices import check_choosable, choose_for_beacon
from sosbox_range.models.range_models import ExactRange, ScaledRange


def test_auto_maps_noise_free_beacons_into_tiny_boxes_and_reports_the_choices(
    data2d: tuple[Path, Path], tmp_path: Path, sosbox_cli: Callable[..., Run]
) -> None:
    out = tmp_path / "auto.json"
    run = sosbox_cli(
        "map", data2d[0], "--truth", data2d[1], "--model", "scale", "--error-bound", "auto",
        "-o", out,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    doc = json.loads(out.read_text())
    chosen = doc["settings"]["chosen"]
    assert doc["settings"]["error_bound"] == "auto" and doc["settings"]["min_size"] == "auto"
    assert set(chosen) == {"error_bound", "min_size", "scale_resolution", "outliers"}
    for b in doc["beacons"]:
        truth = BEACONS_2D[b["id"]]
        assert b["contains_truth"] and b["status"] == "ok"
        assert b["size"] < 1e-3  # noise-free: the band is the ranges' resolution
        assert np.linalg.norm(np.subtract(b["estimate"], truth)) < 1e-3
        assert b["centre"] is not None and b["point_estimate"]["within_band"] == 36
        e = b["chosen"]["error_bound"]["value"]
        assert 0 < e < 1e-3 and chosen["error_bound"]["per_beacon"][b["id"]] == e
        budget = b["budget"]
        assert budget["c_lo"] == 0 and budget["c_hi"] == 0  # the truth fits every range
        assert b["outliers_tolerated"] == budget["tolerated"] == 1  # 0 + ceil(sqrt(1))
        assert b["tightening"]["done"] and b["tightening"]["after"] <= b["tightening"]["before"]
    assert "chosen from each beacon's data" in run.stdout
    assert "guarantee, conditional on those choices:" in run.stdout


def test_auto_keeps_the_truth_with_gross_outliers(
    tmp_path: Path, sosbox_cli: Callable[..., Run]
) -> None:
    rng = np.random.default_rng(5)
    pos = synthetic.circle(40)
    beacon = np.array([2.5, -1.5])
    r = synthetic.ranges(pos, beacon) / 0.95 + rng.normal(0.0, 0.05, 40)
    wrong = rng.choice(40, 4, replace=False)
    r[wrong] += rng.uniform(3.0, 6.0, 4)
    ranges = synthetic.write_measurements(tmp_path / "r.csv", pos, {"b": beacon}, {"b": r})
    truth = synthetic.write_truth(tmp_path / "t.csv", {"b": beacon})
    out = tmp_path / "o.json"
    run = sosbox_cli(
        "map", ranges, "--truth", truth, "--model", "scale", "--error-bound", "auto", "-o", out
    )
    assert run.returncode == 0, run.stderr
    (b,) = json.loads(out.read_text())["beacons"]
    assert b["contains_truth"] and b["error"] < 0.2
    assert b["budget"]["c_lo"] <= 4 <= b["outliers_tolerated"]
    assert b["scale"]["lo"] <= 0.95 <= b["scale"]["hi"]
    assert 0.05 < b["chosen"]["error_bound"]["value"] < 0.3  # 2 sigma of 0.05, not the outliers


def test_a_given_value_overrides_the_choice() -> None:
    args = {"scale_resolution": None, "scale_model": True, "outliers_given": False, "auto_k": 1.0}
    auto = data_choices(error_bounds=["auto"], min_size=None, tighten=None, **args)
    assert auto.choose == {"error_bound", "min_size", "scale_resolution"}
    assert auto.auto_outliers == 1.0 and auto.tighten and auto.point_estimate
    given = data_choices(error_bounds=["auto"], min_size=0.05, tighten=False, **args)
    assert given.choose == {"error_bound", "scale_resolution"} and not given.tighten
    fixed = data_choices(error_bounds=[1.0], min_size=None, tighten=None, **args)
    assert fixed.choose == frozenset() and fixed.auto_outliers is None and not fixed.tighten
    asked = data_choices(error_bounds=[1.0], min_size="auto", tighten=None, **args)
    assert asked.choose == {"min_size"}
    exact = data_choices(error_bounds=[], min_size="auto", tighten=None, **args)
    assert exact.choose == frozenset()  # no band to choose a leaf from


def test_chosen_values_are_rounded_to_three_digits_the_band_upwards() -> None:
    rng = np.random.default_rng(1)
    pos = synthetic.circle(60)
    beacon = np.array([1.0, 2.0])
    r = synthetic.ranges(pos, beacon) + rng.normal(0.0, 0.2, 60)
    choice = choose_for_beacon(
        BeaconData("b", pos, r),
        ScaledRange(0.0),
        Settings(),
        frozenset({"error_bound", "min_size", "scale_resolution"}),
    )
    band = choice.chosen["error_bound"]
    assert isinstance(choice.model, ScaledRange)
    e = choice.model.error_bound
    assert e == band["value"] >= 2 * band["sigma"] and float(f"{e:.3g}") == e
    assert 0.25 < e < 0.7  # 2 sigma of 0.2, from the beacon's own fit
    assert choice.settings.min_size == choice.chosen["resolution"]["min_size"]
    assert choice.settings.min_size <= (e / 10) ** 2 * 1.0001


def test_the_exact_model_has_no_band_to_choose() -> None:
    with pytest.raises(ConfigError, match="no error band"):
        check_choosable(ExactRange(), ["error_bound"])
    with pytest.raises(ConfigError, match="cannot choose"):
        check_choosable(ScaledRange(0.0), ["colour"])


def test_auto_is_a_value_of_the_number_flags() -> None:
    assert number_or_auto("auto") == "auto" and number_or_auto("0.5") == 0.5
    with pytest.raises(Exception, match="a number or auto"):
        number_or_auto("1_0")


def test_the_bare_command_is_the_scale_model_with_every_setting_chosen(
    data2d: tuple[Path, Path], tmp_path: Path, sosbox_cli: Callable[..., Run]
) -> None:
    """No flag at all: the same beacons, bit for bit, as ``--model scale --error-bound auto``."""
    bare, explicit = tmp_path / "bare.json", tmp_path / "explicit.json"
    assert sosbox_cli("map", data2d[0], "-o", bare, "--quiet").returncode == 0
    flags = ("--model", "scale", "--error-bound", "auto", "--outliers", "auto", "--tighten")
    assert sosbox_cli("map", data2d[0], *flags, "-o", explicit, "--quiet").returncode == 0
    a, b = (json.loads(p.read_text()) for p in (bare, explicit))
    strip = ("elapsed",)
    assert [{k: v for k, v in x.items() if k not in strip} for x in a["beacons"]] == [
        {k: v for k, v in x.items() if k not in strip} for x in b["beacons"]
    ]
    assert a["settings"]["model"] == "scaled" and a["settings"]["tighten"] is True


def test_a_coarse_given_leaf_on_noise_free_ranges_still_finds_a_witness(
    data2d: tuple[Path, Path], tmp_path: Path, sosbox_cli: Callable[..., Run]
) -> None:
    """A leaf of 0.1 m^2 against a band of ~1e-5 m: the witness of c_hi is the beacon's own fit.

    The fits near coarse leaves can stall short of a band that narrow; without a
    witness at the truth the budget would be most of the ranges and the paving
    explode (it did: 2808 m^2, unfinished).
    """
    out = tmp_path / "coarse.json"
    run = sosbox_cli("map", data2d[0], "--truth", data2d[1], "--min-size", "0.1", "-o", out)
    assert run.returncode == 0, run.stderr
    for b in json.loads(out.read_text())["beacons"]:
        assert b["status"] == "ok" and b["contains_truth"], b["id"]
        assert b["budget"]["c_hi"] == 0 and b["outliers_tolerated"] == 1
        assert b["size"] < 0.05
