"""``sosbox calibrate`` and :mod:`sosbox_range.mapping.calibration`: a certified range scale.

Synthetic data read with a known scale (noise within the error bound, gross
outliers) must give an interval holding the true scale, never pruning it even
next to the beacon; the command writes the calibration file atomically and
refuses bad input with one line; on Plaza1 the interval from three beacons
holds the least-squares scale of the fourth.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import synthetic
from bad_input_support import (
    assert_refused_in_process,
    assert_refused_in_subprocess,
    run_in_process,
)
from template_checks import assert_same_template

from sosbox.plugin_api import DataError
from sosbox_range.cli.calibrate_command import command
from sosbox_range.hooks import sosbox_cli_commands
from sosbox_range.io.measurements import Measurements, load_measurements, load_truth, plaza1
from sosbox_range.mapping.calibration import (
    FORMAT,
    calibrate,
    calibrate_beacon,
    distance_bracket,
    load_calibration,
)
from sosbox_range.models.range_models import ScaledRange

TRUE_SCALE = 0.934
E = 0.3
BEACONS_2D = {"A": np.array([3.137, -2.281]), "B": np.array([-6.412, 4.873])}
BEACONS_3D = {"A": np.array([3.137, -2.281, 1.5]), "B": np.array([-6.412, 4.873, -2.0])}


def _scaled_ranges(
    positions: np.ndarray, beacon: np.ndarray, rng: np.random.Generator, outliers: float = 0.1
) -> np.ndarray:
    """Ranges ``(d + noise) / s`` with ``|noise| <= 0.9 E``, a share ``outliers`` of them wrong."""
    d = synthetic.ranges(positions, beacon)
    r = (d + rng.uniform(-0.9 * E, 0.9 * E, d.shape)) / TRUE_SCALE
    wrong = rng.choice(d.size, int(outliers * d.size), replace=False)
    r[wrong] = rng.uniform(0.0, 40.0, wrong.size)
    return np.maximum(r, 0.0)


def _dataset(tmp_path: Path, dim: int, seed: int = 1) -> tuple[Path, Path]:
    rng = np.random.default_rng(seed)
    beacons = BEACONS_2D if dim == 2 else BEACONS_3D
    pos = np.concatenate([synthetic.circle(60, dim=dim), synthetic.lawnmower(60, dim=dim)])
    r = {b: _scaled_ranges(pos, x, rng) for b, x in beacons.items()}
    return (
        synthetic.write_measurements(tmp_path / "ranges.csv", pos, beacons, r),
        synthetic.write_truth(tmp_path / "surveyed.csv", beacons),
    )


def _exact_d2(p: np.ndarray, x: np.ndarray | tuple[float, ...]) -> Fraction:
    """``|p - x|^2`` in rationals."""
    return sum(
        ((Fraction(float(a)) - Fraction(float(b))) ** 2 for a, b in zip(p, x, strict=True)),
        Fraction(0),
    )


def _exact_band(s: Fraction, r: float, e: float, d2: Fraction) -> bool:
    """``|s r - d| <= e`` exactly, ``d = sqrt(d2)``."""
    sr = s * Fraction(r)
    below = sr - Fraction(e) <= 0 or (sr - Fraction(e)) ** 2 <= d2
    return below and d2 <= (sr + Fraction(e)) ** 2


def _oracle_hull(
    positions: np.ndarray, ranges: np.ndarray, beacon: np.ndarray, e: float, k: int
) -> tuple[float, float]:
    """The hull of the ``s`` covered by at least ``N - k`` intervals ``[(d - e)/r, (d + e)/r]``."""
    d = synthetic.ranges(positions, beacon)
    events = sorted([(v, 0) for v in (d - e) / ranges] + [(v, 1) for v in (d + e) / ranges])
    need, count, hits = ranges.size - k, 0, []
    for v, closing in events:
        count += 0 if closing else 1
        if count >= need:
            hits.append(v)
        count -= 1 if closing else 0
    return min(hits), max(hits)


# -- distances and soundness ---------------------------------------------------------------


def test_distance_bracket_is_exact_and_tight() -> None:
    rng = np.random.default_rng(3)
    beacon = (0.1, -2.7, 3.3)
    pos = np.concatenate([rng.normal(0, 30, (200, 3)), [[0.1, -2.7, 3.3]]])
    lo, hi = distance_bracket(pos, beacon)
    for p, a, b in zip(pos, lo, hi, strict=True):
        d2 = _exact_d2(p, beacon)
        assert Fraction(a) ** 2 <= d2 <= Fraction(b) ** 2
        assert b <= math.nextafter(a, math.inf)
    assert lo[-1] == hi[-1] == 0.0


@pytest.mark.parametrize("verify", ["margin", "exact"])
def test_true_scale_never_pruned_next_to_the_beacon(verify: str) -> None:
    """Bands at their edges, robots within E of the beacon: the true s survives, k = 0."""
    from sosbox.plugin_api import Settings

    beacon = np.array([1.25, -0.75])
    rng = np.random.default_rng(7)
    near = beacon + rng.uniform(-0.2, 0.2, (40, 2))
    far = beacon + rng.normal(0, 15, (60, 2))
    pos = np.concatenate([near, far, [beacon]])
    d = synthetic.ranges(pos, beacon)
    edge = np.where(rng.random(d.size) < 0.5, -1.0, 1.0) * E * (1 - 1e-12)
    r = np.maximum((d + edge) / TRUE_SCALE, 0.0)
    s = Fraction(TRUE_SCALE)
    d2 = [_exact_d2(p, beacon) for p in pos]
    keep = np.array([_exact_band(s, ri, E, q) for ri, q in zip(r, d2, strict=True)])
    assert keep.sum() > 90
    pos, r = pos[keep], r[keep]
    model = ScaledRange(E, (0.8, 1.2))
    got = calibrate_beacon("b", pos, r, beacon, model, Settings(min_size=1e-6, verify=verify))
    assert got.lo is not None and got.hi is not None
    assert got.lo <= TRUE_SCALE <= got.hi
    lo, hi = _oracle_hull(pos[r > 0], r[r > 0], beacon, E, 0)
    assert got.lo <= lo and hi <= got.hi


@pytest.mark.parametrize("dim", [2, 3])
def test_synthetic_interval_holds_the_true_scale_and_is_narrow(tmp_path: Path, dim: int) -> None:
    ranges, surveyed = _dataset(tmp_path, dim)
    data = load_measurements(ranges)
    cal = calibrate(data, load_truth(surveyed, dim), error_bound=E, outlier_fraction=0.12)
    assert cal.dim == dim
    assert cal.lo <= TRUE_SCALE <= cal.hi
    assert cal.width < 0.02
    for b in cal.per_beacon:
        assert b.lo is not None and b.hi is not None
        assert b.lo <= TRUE_SCALE <= b.hi
        assert b.outliers_tolerated == math.floor(0.12 * b.n_measurements)
        lo, hi = _oracle_hull(
            data.beacon(b.id).positions,
            data.beacon(b.id).ranges,
            (BEACONS_2D if dim == 2 else BEACONS_3D)[b.id],
            E,
            b.outliers_tolerated,
        )
        assert b.lo <= lo and hi <= b.hi
    assert cal.lo == max(b.lo for b in cal.per_beacon if b.lo is not None)
    assert cal.bounded_by[0] in {b.id for b in cal.per_beacon if b.lo == cal.lo}


def test_too_few_outliers_tolerated_is_an_error(tmp_path: Path) -> None:
    ranges, surveyed = _dataset(tmp_path, 2)
    with pytest.raises(DataError, match="inconsistent calibration"):
        calibrate(load_measurements(ranges), load_truth(surveyed), error_bound=E)


def _two_scales(tmp_path: Path) -> tuple[Path, Path]:
    """Beacon A read with scale 0.9, beacon B with 1.0, noise-free."""
    pos = synthetic.circle(30)
    r = {"A": synthetic.ranges(pos, BEACONS_2D["A"]) / 0.9}
    r["B"] = synthetic.ranges(pos, BEACONS_2D["B"])
    return (
        synthetic.write_measurements(tmp_path / "ranges.csv", pos, BEACONS_2D, r),
        synthetic.write_truth(tmp_path / "surveyed.csv", BEACONS_2D),
    )


def test_empty_intersection_names_both_beacons(tmp_path: Path) -> None:
    """Two beacons that disagree: a tie (robust), or the two ends named (every beacon)."""
    ranges, surveyed = _two_scales(tmp_path)
    data, truth = load_measurements(ranges), load_truth(surveyed)
    with pytest.raises(DataError, match=r"no majority: 2 groups of 1 .*'A' \[0\.89.*'B' \[0\.99"):
        calibrate(data, truth, error_bound=0.01)
    with pytest.raises(DataError, match=r"beacon 'B' needs s >= .* beacon 'A' needs s <= "):
        calibrate(data, truth, error_bound=0.01, robust=False)


def test_beacon_choice(tmp_path: Path) -> None:
    ranges, surveyed = _two_scales(tmp_path)
    data, truth = load_measurements(ranges), load_truth(surveyed)
    only_a = calibrate(data, truth, error_bound=0.01, beacons=["A"])
    assert only_a.lo <= 0.9 <= only_a.hi and only_a.bounded_by == ("A", "A")
    with pytest.raises(DataError, match="beacon 'Z' is not surveyed"):
        calibrate(data, truth, error_bound=0.01, beacons=["Z"])
    no_ranges = Measurements(data.source, 2, (data.beacon("A"),))
    with pytest.raises(DataError, match="surveyed beacon 'B' has no ranges"):
        calibrate(no_ranges, truth, error_bound=0.01)


# -- the calibration file ------------------------------------------------------------------


def _write_json(path: Path, doc: object) -> Path:
    path.write_text(json.dumps(doc))
    return path


GOOD = {"format": FORMAT, "format_version": 1, "scale": {"lo": 0.93, "hi": 0.94}, "dim": 2}


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ("not json {", "not JSON"),
        ({"format": "sosbox-result"}, '"format" is not'),
        ([1, 2], '"format" is not'),
        ({**GOOD, "format_version": 3}, r"format_version 3 \(expected 1 or 2\)"),
        ({**GOOD, "scale": {"lo": 0.94, "hi": 0.93}}, "0 < lo < hi"),
        ({**GOOD, "scale": {"lo": 0.94, "hi": 0.94}}, "0 < lo < hi"),
        ({**GOOD, "scale": {"lo": "a", "hi": 0.94}}, "finite numbers"),
        ({**GOOD, "scale": None}, "finite numbers"),
        ({**GOOD, "dim": 3}, "made from 3-D data, but the measurements are 2D"),
    ],
)
def test_load_calibration_refuses(tmp_path: Path, doc: object, message: str) -> None:
    path = tmp_path / "cal.json"
    path.write_text(doc) if isinstance(doc, str) else _write_json(path, doc)
    with pytest.raises(DataError, match=message) as info:
        load_calibration(path, 2)
    assert "\n" not in str(info.value)


def test_load_calibration_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="cannot read the calibration file"):
        load_calibration(tmp_path / "nope.json", 2)


# -- the command ---------------------------------------------------------------------------


def test_command_is_registered() -> None:
    assert [c.name for c in sosbox_cli_commands()] == ["map", "calibrate", "locate"]
    assert command().name == "calibrate"


@pytest.mark.parametrize("dim", [2, 3])
def test_cli_writes_the_calibration(
    tmp_path: Path, dim: int, capsys: pytest.CaptureFixture[str]
) -> None:
    ranges, surveyed = _dataset(tmp_path, dim)
    out = tmp_path / "out" / "cal.json"
    argv = [str(ranges), "--beacons", str(surveyed), "--error-bound", str(E)]
    status, err = run_in_process("calibrate", [*argv, "--outliers", "0.12", "-o", str(out)], capsys)
    assert status == 0, err
    assert sorted(p.name for p in out.parent.iterdir()) == ["cal.json"]  # no temporary left
    doc = json.loads(out.read_text())
    assert doc["format"] == FORMAT and doc["dim"] == dim
    assert set(doc["per_beacon"]) == {"A", "B"}
    assert set(doc["per_beacon"]["A"]) >= {"lo", "hi", "n_measurements", "outliers_tolerated"}
    assert doc["bounded_by"]["lo"] in {"A", "B"}
    lo, hi = load_calibration(out, dim)
    assert (lo, hi) == (doc["scale"]["lo"], doc["scale"]["hi"])
    assert lo <= TRUE_SCALE <= hi
    with pytest.raises(DataError, match="measurements are"):
        load_calibration(out, 5 - dim)


def _workspace(t: Path) -> Path:
    _two_scales(t)
    (t / "out").mkdir()
    (t / "out" / "cal.json").write_text("old\n")
    (t / "other.csv").write_text("beacon_id,x,y\nZ,1,2\n")
    return t


def _argv(t: Path, *extra: str) -> list[str]:
    base = [str(t / "ranges.csv"), "--beacons", str(t / "surveyed.csv"), "--quiet"]
    return [*base, "-o", str(t / "out" / "cal.json"), "--error-bound", "0.01", *extra]


BAD = {
    "reversed interval": (["--scale-interval", "1.2", "0.8"], "--scale-interval: "),
    "NaN interval": (["--scale-interval", "nan", "1.2"], "--scale-interval: "),
    "non-positive interval": (["--scale-interval", "0", "1.2"], "--scale-interval: "),
    "negative error bound": (["--error-bound", "-1"], "--error-bound: "),
    "zero resolution": (["--resolution", "0"], "--resolution: "),
    "bad outliers": (["--outliers", "1"], "--outliers: "),
    "beacon not surveyed": (["--beacon", "Z"], "beacon 'Z' is not surveyed"),
    "empty intersection": ([], "inconsistent calibration"),
    "one beacon inconsistent": (["--beacon", "A", "--scale-interval", "1", "1.2"], "fits beacon"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_cli_refuses_bad_input(
    tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]
) -> None:
    t = _workspace(tmp_path)
    extra, message = BAD[case]
    assert_refused_in_process("calibrate", _argv(t, *extra), t, message, capsys)


def test_cli_refuses_in_a_real_process(tmp_path: Path) -> None:
    """No traceback leaks and the old output stays as it was."""
    t = _workspace(tmp_path)
    assert_refused_in_subprocess("calibrate", _argv(t), t, "inconsistent calibration")


def test_cli_refuses_surveyed_beacons_without_ranges(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t = _workspace(tmp_path)
    argv = _argv(t)
    argv[2] = str(t / "other.csv")
    assert_refused_in_process("calibrate", argv, t, "surveyed beacon 'Z' has no ranges", capsys)


@pytest.mark.parametrize("which", ["ranges.csv", "surveyed.csv"])
def test_cli_refuses_output_equal_to_an_input(
    tmp_path: Path, which: str, capsys: pytest.CaptureFixture[str]
) -> None:
    t = _workspace(tmp_path)
    argv = _argv(t)
    argv[argv.index("-o") + 1] = str(t / which)
    assert_refused_in_process("calibrate", argv, t, "would destroy the input", capsys)


def test_cli_refuses_3d_calibration_for_2d(tmp_path: Path) -> None:
    """The file of 3D data is refused for 2D measurements (what ``sosbox map`` will do)."""
    ranges, surveyed = _dataset(tmp_path, 3)
    out = tmp_path / "cal.json"
    cal = calibrate(load_measurements(ranges), load_truth(surveyed, 3), E, 0.12)
    _write_json(out, cal.to_dict())
    assert load_calibration(out, 3) == (cal.lo, cal.hi)
    with pytest.raises(DataError, match="3-D data, but the measurements are 2D"):
        load_calibration(out, 2)


# -- Plaza1 --------------------------------------------------------------------------------


def test_plaza1_leave_one_out_holds_the_least_squares_scale() -> None:
    """Calibrated on beacons 5, 6, 0 (E = 1 m), the interval holds beacon 1's s_ls."""
    ds = plaza1()
    data, truth = load_measurements(ds.ranges), load_truth(ds.beacons)
    left = data.beacon("1")
    d = synthetic.ranges(left.positions, np.asarray(truth["1"]))
    s_ls = float(np.sum(d * left.ranges) / np.sum(left.ranges**2))
    cal = calibrate(data, truth, error_bound=1.0, outlier_fraction=0.08, beacons=["5", "6", "0"])
    assert cal.lo <= s_ls <= cal.hi
    assert cal.width < 0.01


def test_a_guard_stopping_the_search_keeps_the_interval_sound(tmp_path: Path) -> None:
    from sosbox.plugin_api import Settings

    ranges, surveyed = _dataset(tmp_path, 2)
    data, truth = load_measurements(ranges), load_truth(surveyed)
    cal = calibrate(data, truth, E, 0.12, settings=Settings(max_boxes=3))
    assert not any(b.complete for b in cal.per_beacon)
    assert cal.lo <= TRUE_SCALE <= cal.hi


def test_the_calibration_tables_are_the_sympy_family() -> None:
    """The 1-D family is built from coefficient tables (no sympy at run time)."""
    from sosbox_range.mapping.calibration import _template, declare

    assert_same_template(_template(), declare().template, np.random.default_rng(7))
