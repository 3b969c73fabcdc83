"""The baselines honour the range scale: fitted under a scale model, or a known ``--scale``.

Synthetic ranges read with a known scale ``s = 0.9`` (``r = d / s``): each
method's fitted ``s`` and position are compared with the truth; without the
scale fit they are metres off (what the fit repairs).
"""

from __future__ import annotations

import numpy as np
import pytest
import synthetic

from sosbox.plugin_api import ConfigError
from sosbox_range.estimators.registry import ESTIMATORS, EstimateResult, Start, get_estimator
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.search import map_beacon
from sosbox_range.models.range_models import ScaledRange

SCALE = 0.9
X2 = np.array([3.137, -2.281])
X3 = np.array([3.137, -2.281, 1.5])


def _beacon(dim: int, noise: float = 0.0, seed: int = 0) -> BeaconData:
    pos = np.concatenate([synthetic.circle(30, dim=dim), synthetic.lawnmower(30, dim=dim)])
    x = X2 if dim == 2 else X3
    d = synthetic.ranges(pos, x)
    d = d + np.random.default_rng(seed).uniform(-noise, noise, d.shape)
    return BeaconData("A", pos, np.asarray(d / SCALE, dtype=np.float64))


def _run(
    method: str, beacon: BeaconData, model: ScaledRange | None, **options: object
) -> EstimateResult:
    start = Start(tuple(float(v) for v in beacon.positions.mean(axis=0)))
    est = get_estimator(method)
    return est.estimate(
        beacon, options, truth=list(X2 if beacon.dim == 2 else X3), start=start, model=model
    )


#: Method -> (tolerance on s, on the position in metres) for exact ranges.
EXACT = {
    "trilat": (1e-9, 1e-6),
    "lm": (1e-9, 1e-6),
    "robust-lm": (1e-7, 1e-5),
    "occgrid": (0.0026, 0.75),
}


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("method", sorted(ESTIMATORS))
def test_a_scale_model_fits_the_true_scale(method: str, dim: int) -> None:
    beacon = _beacon(dim)
    s_tol, x_tol = EXACT[method]
    options: dict[str, object] = {}
    if method == "occgrid" and dim == 3:  # triples vote: fewer of them, a coarser answer
        s_tol, x_tol, options = 0.0026, 1.0, {"max_pairs": 5000}
    fitted = _run(method, beacon, ScaledRange(0.5), **options)
    assert fitted.status == "ok", fitted.message
    scale = fitted.details["scale"]
    assert scale["interval"] == [0.8, 1.2] and scale["how"] == "fitted"
    assert abs(scale["value"] - SCALE) <= s_tol
    assert fitted.error is not None and fitted.error <= x_tol
    plain = _run(method, beacon, None, **options)
    assert "scale" not in plain.details
    assert plain.error is not None and plain.error > 0.5  # the ranges read 11 % long


@pytest.mark.parametrize("method", ["trilat", "lm", "robust-lm"])
def test_noisy_ranges_fit_close_to_the_true_scale(method: str) -> None:
    fitted = _run(method, _beacon(2, noise=0.05, seed=4), ScaledRange(0.5))
    assert abs(fitted.details["scale"]["value"] - SCALE) < 0.01
    assert fitted.error is not None and fitted.error < 0.15


@pytest.mark.parametrize("method", sorted(ESTIMATORS))
def test_the_fitted_scale_stays_in_the_interval(method: str) -> None:
    """A calibration's interval missing the true scale: the fit stays within it."""
    fitted = _run(method, _beacon(2), ScaledRange(0.5, (0.95, 1.05)))
    assert 0.95 <= fitted.details["scale"]["value"] <= 1.05
    assert fitted.details["scale"]["interval"] == [0.95, 1.05]


def test_trilat_reports_a_clipped_scale() -> None:
    fitted = _run("trilat", _beacon(2), ScaledRange(0.5, (0.95, 1.05)))
    assert fitted.details["scale"] == {
        "value": 0.95,
        "interval": [0.95, 1.05],
        "how": "clipped to the interval",
    }


def test_occgrid_scale_step_needs_the_scale_model() -> None:
    fine = _run("occgrid", _beacon(2), ScaledRange(0.5), scale_step=0.001)
    assert abs(fine.details["scale"]["value"] - SCALE) <= 0.0006
    with pytest.raises(ConfigError, match="option 'scale_step' needs --model scale"):
        _run("occgrid", _beacon(2), None, scale_step=0.001)
    with pytest.raises(ConfigError, match="option 'scale_step' must be a finite number > 0"):
        _run("occgrid", _beacon(2), ScaledRange(0.5), scale_step=0)


@pytest.mark.parametrize("method", ["trilat", "lm", "occgrid"])
def test_a_known_scale_reaches_the_baselines(method: str) -> None:
    """``--scale S`` multiplies the ranges before the baseline sees them (the mapping path)."""
    beacon = _beacon(2)
    known = map_beacon(beacon, MapOptions(method=method, range_scale=SCALE), truth=X2.tolist())
    plain = map_beacon(beacon, MapOptions(method=method), truth=X2.tolist())
    assert known.error is not None and plain.error is not None
    assert known.error <= EXACT[method][1] and plain.error > 0.5
    reported = get_estimator(method).estimate(beacon, range_scale=SCALE)
    assert reported.details["scale"] == {"value": SCALE, "how": "known (--scale)"}
