"""``sosbox calibrate --error-bound auto``: the band chosen from the surveyed beacons.

Expectations are independent of the code under test: the noise the synthetic
ranges were drawn with (its true ``sigma``, hence the true ``2 sigma``), the
scale they were read with, the number of ranges written, and on Plaza1 the
least-squares ratio ``sum d r / sum r^2`` of the true distances to the ranges.
"""

from __future__ import annotations

import json
from pathlib import Path

import band_sets
import numpy as np
import pytest
import synthetic
from bad_input_support import assert_refused_in_process, run_in_process

from sosbox.cli.main import main
from sosbox_range.io.measurements import (
    BeaconData,
    Measurements,
    load_measurements,
    load_truth,
    plaza1,
)
from sosbox_range.mapping.calibration import calibrate, load_calibration

S0 = 0.934
#: The chosen band is within this factor of the true ``2 sigma`` (either way).
FACTOR = 1.25
BEACONS = {
    "A": np.array([3.137, -2.281]),
    "B": np.array([-6.412, 4.873]),
    "C": np.array([7.5, 6.2]),
    "D": np.array([-4.0, -7.3]),
}


def _calibrate(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """``sosbox calibrate ARGV`` in-process, which must succeed: its standard output."""
    status = main(["calibrate", *argv])
    out, err = capsys.readouterr()
    assert status == 0, err
    return out


def _uniform(tmp_path: Path, half: float = 0.3, seed: int = 5) -> tuple[Path, Path, int]:
    """Four beacons, ranges ``(d + U(-half, half)) / S0``: the files and the number of ranges."""
    rng = np.random.default_rng(seed)
    pos = np.concatenate([synthetic.circle(60), synthetic.lawnmower(60)])
    r = {
        b: (synthetic.ranges(pos, x) + rng.uniform(-half, half, pos.shape[0])) / S0
        for b, x in BEACONS.items()
    }
    ranges = synthetic.write_measurements(tmp_path / "ranges.csv", pos, BEACONS, r)
    return ranges, synthetic.write_truth(tmp_path / "surveyed.csv", BEACONS), pos.shape[0] * 4


@pytest.mark.parametrize("sigma", [0.05, 0.2])
def test_gaussian_noise_gives_about_two_sigma_and_holds_the_scale(sigma: float) -> None:
    bs = band_sets.noisy(sigma=sigma, scale=S0, n=200)
    cal = calibrate(Measurements("noisy", 2, bs.beacons), bs.truth, "auto", auto_outliers=1.0)
    assert cal.chosen is not None
    assert 2 * sigma / FACTOR <= cal.chosen.value <= 2 * sigma * FACTOR
    assert cal.settings["error_bound"] == cal.chosen.value
    assert cal.lo <= S0 <= cal.hi
    assert cal.chosen.band.n_residuals == sum(len(b.ranges) for b in bs.beacons)


def test_a_survey_error_does_not_narrow_the_band() -> None:
    """Beacon D surveyed 2 m off: the band is no narrower, the interval still holds s0."""
    rng = np.random.default_rng(11)
    pos = np.concatenate([synthetic.circle(60), synthetic.lawnmower(60)])
    sigma = 0.1
    beacons = tuple(
        BeaconData(b, pos, (synthetic.ranges(pos, x) + rng.normal(0, sigma, pos.shape[0])) / S0)
        for b, x in BEACONS.items()
    )
    truth = {b: tuple(map(float, x)) for b, x in BEACONS.items()}
    truth["D"] = (truth["D"][0] + 2.0, truth["D"][1])
    cal = calibrate(Measurements("off", 2, beacons), truth, "auto", auto_outliers=1.0)
    assert cal.chosen is not None
    assert 2 * sigma / FACTOR <= cal.chosen.value <= 2 * sigma * FACTOR * 1.5
    assert cal.lo <= S0 <= cal.hi


def test_cli_uniform_noise_records_the_choice(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    half = 0.3
    ranges, surveyed, n = _uniform(tmp_path, half)
    out = tmp_path / "cal.json"
    argv = [str(ranges), "--beacons", str(surveyed), "--error-bound", "auto", "-o", str(out)]
    text = _calibrate(argv, capsys)
    doc = json.loads(out.read_text())
    settings = doc["settings"]
    chosen = settings["chosen"]["error_bound"]
    true_sigma = half / np.sqrt(3)
    assert 2 * true_sigma / FACTOR <= chosen["value"] <= 2 * true_sigma * FACTOR
    assert true_sigma / FACTOR <= chosen["sigma"] <= true_sigma * FACTOR
    assert abs(chosen["centre"]) < 0.1 * half
    assert chosen["n_residuals"] == n and chosen["source"] == "surveyed"
    assert settings["error_bound"] == chosen["value"] and "rounded up" in chosen["how"]
    assert float(f"{chosen['value']:.3g}") == chosen["value"]
    assert settings["outliers"] == {"mode": "auto", "K": 1.0}  # auto with the band
    lo, hi = load_calibration(out, 2)
    assert lo <= S0 <= hi
    assert f"E = {chosen['value']:g} m" in text
    assert f"guarantee, conditional on the chosen band E = {chosen['value']:g} m" in text
    del doc["settings"]["chosen"]
    (tmp_path / "old.json").write_text(json.dumps(doc))
    assert load_calibration(tmp_path / "old.json", 2) == (lo, hi)


def test_cli_given_outliers_and_given_band_stay_as_given(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ranges, surveyed, _ = _uniform(tmp_path)
    out = tmp_path / "cal.json"
    base = [str(ranges), "--beacons", str(surveyed), "-o", str(out)]
    argv = [*base, "--error-bound", "auto", "--outliers", "0.05", "--quiet"]
    assert run_in_process("calibrate", argv, capsys)[0] == 0
    settings = json.loads(out.read_text())["settings"]
    assert settings["outlier_fraction"] == 0.05 and settings["outliers"] is None
    assert "chosen" in settings
    text = _calibrate([*base, "--error-bound", "0.35"], capsys)
    assert "chosen" not in text and "guarantee" not in text
    settings = json.loads(out.read_text())["settings"]
    assert settings["error_bound"] == 0.35 and "chosen" not in settings
    assert settings["outlier_fraction"] == 0.0 and settings["outliers"] is None


def test_config_auto_band(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ranges, surveyed, _ = _uniform(tmp_path)
    config = tmp_path / "settings.toml"
    config.write_text(f'[calibrate]\nbeacons = "{surveyed}"\nerror_bound = "auto"\n')
    out = tmp_path / "cal.json"
    argv = [str(ranges), "--config", str(config), "-o", str(out), "--quiet"]
    status, err = run_in_process("calibrate", argv, capsys)
    assert status == 0, err
    settings = json.loads(out.read_text())["settings"]
    assert settings["chosen"]["error_bound"]["value"] == settings["error_bound"] > 0


def test_plaza1_auto_band_holds_the_least_squares_scale(capsys: pytest.CaptureFixture[str]) -> None:
    ds = plaza1()
    data, truth = load_measurements(ds.ranges), load_truth(ds.beacons)
    d = np.concatenate([synthetic.ranges(data.beacon(b).positions, truth[b]) for b in truth])
    r = np.concatenate([data.beacon(b).ranges for b in truth])
    s_ls = float(np.sum(d * r) / np.sum(r**2))
    argv = [str(ds.ranges), "--beacons", str(ds.beacons), "--error-bound", "auto"]
    out = _calibrate(argv, capsys)
    line = next(x for x in out.splitlines() if x.startswith("scale in ["))
    lo, hi = (float(v) for v in line[len("scale in [") :].split("]")[0].split(", "))
    assert lo <= s_ls <= hi
    assert hi - lo < 0.01


@pytest.mark.parametrize(
    ("how", "message"),
    [
        ("flag", "argument --error-bound: invalid float value: 'abc' (a number or auto)"),
        ("true", "[calibrate] error_bound: the error bound must be a number or auto, got True"),
        ("text", "[calibrate] error_bound: the error bound must be a number or auto, got 'Auto'"),
    ],
)
def test_bad_error_bounds_are_refused(
    tmp_path: Path, how: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    ranges, surveyed, _ = _uniform(tmp_path)
    argv = [str(ranges), "--beacons", str(surveyed), "--quiet"]
    if how == "flag":
        argv += ["--error-bound", "abc"]
    else:
        config = tmp_path / "settings.toml"
        value = "true" if how == "true" else '"Auto"'
        config.write_text(f"[calibrate]\nerror_bound = {value}\n")
        argv += ["--config", str(config)]
    assert_refused_in_process("calibrate", argv, tmp_path, message, capsys)
