"""The error bound chosen from the data (``--error-bound auto``).

The band is ``E = k sigma_hat + |m|`` (``k = 2``), ``sigma_hat`` a robust
spread of the residuals ``s r - |x - p|`` and ``m`` their robust centre (about
0 at a fit; a range bias otherwise, which the band must cover too):

* at a beacon's own robust fit of ``(x, s)`` (:func:`band_from_fit`) when no
  beacon is surveyed;
* at the surveyed positions ``x`` with ``s`` fitted per beacon
  (:func:`band_from_surveyed`) when some are.

``sigma_hat`` (:func:`robust_sigma`) starts from ``1.4826 MAD`` (50 %
breakdown: up to half the residuals may be gross outliers) and refines it by
a clipped standard deviation: the residuals within ``2.5 sigma`` of the
centre, their RMS about their mean divided by the truncated-normal factor
``sqrt(kappa(2.5))``, iterated (the centre too).  For Gaussian residuals
both are consistent, but a quarter of far outliers inflates the MAD (its
median falls on the inliers' 67th percentile, ``0.97 sigma`` instead of
``0.67 sigma``: +43 %) and not the clipped spread (they lie outside the clip).

``E`` is floored (:func:`band_floor`) at the range resolution (the quantum
the ranges are written with: :func:`range_resolution`) and at
``REL_FLOOR`` times the largest range, so that noise-free data get a positive
band.  The result holds *conditionally* on this band: ranges whose residual
exceeds it are outliers the budget must tolerate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError
from sosbox_range.io.measurements import BeaconData
from sosbox_range.models.bounds import default_box

__all__ = [
    "BAND_FACTOR",
    "REL_FLOOR",
    "Band",
    "Fit",
    "band_floor",
    "band_from_fit",
    "band_from_surveyed",
    "fit_beacon",
    "mad_sigma",
    "range_resolution",
    "robust_sigma",
    "robust_spread",
]

FloatArray = NDArray[np.float64]
Interval = tuple[float, float]

#: ``E = BAND_FACTOR * sigma_hat``.
BAND_FACTOR = 2.0
#: The band is never below ``REL_FLOOR * max(ranges)``.
REL_FLOOR = 1e-6
#: Residuals within ``CLIP * sigma`` of the median enter the clipped spread.
CLIP = 2.5
#: Ranges used by the coarse grid of :func:`fit_beacon` (evenly strided beyond it).
GRID_RANGES = 256
_MAD = 1.4826


def mad_sigma(residuals: FloatArray) -> float:
    """``1.4826 median |r_i - median r|``: the Gaussian-consistent MAD spread."""
    r = np.asarray(residuals, dtype=np.float64)
    return float(_MAD * np.median(np.abs(r - np.median(r))))


def _kappa(c: float) -> float:
    """Variance of N(0, 1) truncated to ``[-c, c]``: ``1 - 2c phi(c) / (2 Phi(c) - 1)``."""
    phi = math.exp(-c * c / 2) / math.sqrt(2 * math.pi)
    return 1.0 - 2 * c * phi / math.erf(c / math.sqrt(2))


def robust_spread(
    residuals: FloatArray, clip: float = CLIP, iterations: int = 30
) -> tuple[float, float]:
    """``(centre, sigma)``: the clipped mean and spread of ``residuals``, from the median and MAD.

    Iterates ``K = {i : |r_i - m| <= clip sigma}``, ``m <- mean(r_K)``, ``sigma <-
    sqrt(mean((r_K - m)^2) / kappa(clip))`` to a fixed point (relative change
    below ``1e-6``).  The centre moves too, so that one-sided outliers (NLOS
    ranges, all too long) that shift the median do not inflate the spread.
    """
    r = np.asarray(residuals, dtype=np.float64)
    if r.size == 0:
        raise DataError("no residuals to estimate a spread from")
    m = float(np.median(r))
    sigma = mad_sigma(r)
    if sigma == 0.0:
        return m, 0.0
    kappa = _kappa(clip)
    for _ in range(iterations):
        kept = r[np.abs(r - m) <= clip * sigma]
        if kept.size == 0:
            break
        new_m = float(np.mean(kept))
        new = math.sqrt(float(np.mean((kept - new_m) ** 2)) / kappa)
        done = abs(new - sigma) <= 1e-6 * sigma and abs(new_m - m) <= 1e-6 * sigma
        m, sigma = new_m, new
        if done:
            break
    return m, sigma


def robust_sigma(residuals: FloatArray, clip: float = CLIP) -> float:
    """The spread of :func:`robust_spread`."""
    return robust_spread(residuals, clip)[1]


def _significant_digits(values: FloatArray) -> int:
    """The most significant decimal digits any value needs (16 when one is not a short decimal).

    A value within 4 ulps of a decimal of at most 12 significant digits counts as that decimal.
    """
    most = 0
    for v in np.unique(np.abs(values[values != 0])):
        text = f"{float(v):.12g}"
        if abs(float(text) - float(v)) > 4 * np.spacing(v):
            return 16
        mantissa = text.split("e")[0].replace(".", "").lstrip("0").rstrip("0")
        most = max(most, len(mantissa))
    return most


def _step(values: FloatArray) -> float:
    """The spacing every value is a multiple of (from the smallest gap), or 0 if there is none."""
    u = np.unique(values)
    if u.size < 20:
        return 0.0
    step = float(np.min(np.diff(u)))
    k = (u - u[0]) / step
    tol = 1e-6 + 4 * np.finfo(np.float64).eps * float(np.max(np.abs(u))) / step
    return step if bool(np.all(np.abs(k - np.round(k)) <= tol)) else 0.0


def range_resolution(ranges: FloatArray) -> float:
    """The quantum the ranges were written with (0 when they look continuous).

    The coarser of two readings: decimal digits (``G`` significant digits at
    most and the largest range ``< 10^(e+1)`` give ``10^(e + 1 - G)``, which is
    ``10^-D`` for a fixed ``D`` decimals and the largest range's last digit for
    a fixed number of significant ones), and a common spacing of the values
    (ranges that are all multiples of their smallest gap, e.g. 1/256 m steps;
    only with at least 20 distinct values).
    """
    r = np.asarray(ranges, dtype=np.float64)
    top = float(np.max(np.abs(r))) if r.size else 0.0
    if top == 0.0:
        return 0.0
    digits = _significant_digits(r)
    decimal = 0.0 if digits > 15 else 10.0 ** (math.floor(math.log10(top)) + 1 - digits)
    return max(decimal, _step(r))


def band_floor(ranges: FloatArray) -> tuple[float, float]:
    """``(floor, resolution)``: ``floor = max(resolution, REL_FLOOR * max |r|)``."""
    r = np.asarray(ranges, dtype=np.float64)
    q = range_resolution(r)
    return max(q, REL_FLOOR * float(np.max(np.abs(r)))), q


@dataclass(frozen=True)
class Fit:
    """A robust fit of one beacon: position ``x``, scale ``s``, residuals ``s r - |x - p|``."""

    x: tuple[float, ...]
    s: float
    residuals: FloatArray


@dataclass(frozen=True)
class Band:
    """The chosen error bound and how it was chosen.

    Attributes
    ----------
    error_bound
        ``E = max(BAND_FACTOR * sigma + |centre|, floor)``.
    sigma, centre
        The robust spread and centre of the residuals (:func:`robust_spread`);
        the centre is about 0 at a good fit, a bias of the ranges otherwise.
    sigma_mad
        Their ``1.4826 MAD`` (for comparison).
    floor, resolution
        The floor and the range quantum it comes from (:func:`band_floor`).
    source
        ``fit`` (a beacon's own fit) or ``surveyed`` (beacons at known positions).
    n_residuals
        How many residuals the spread is of.
    scales
        The fitted scale per beacon (1.0 without an unknown scale).
    how
        One sentence for the table footer and the JSON.
    """

    error_bound: float
    sigma: float
    centre: float
    sigma_mad: float
    floor: float
    resolution: float
    source: str
    n_residuals: int
    scales: dict[str, float]
    how: str

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``settings.chosen.error_bound``)."""
        return {
            "value": self.error_bound,
            "sigma": self.sigma,
            "centre": self.centre,
            "sigma_mad": self.sigma_mad,
            "floor": self.floor,
            "resolution": self.resolution,
            "source": self.source,
            "n_residuals": self.n_residuals,
            "scales": dict(self.scales),
            "how": self.how,
        }


def _residuals(theta: FloatArray, p: FloatArray, r: FloatArray, scaled: bool) -> FloatArray:
    n = p.shape[1]
    s = theta[n] if scaled else 1.0
    return np.asarray(s * r - np.linalg.norm(theta[:n] - p, axis=1), dtype=np.float64)


def _jacobian(theta: FloatArray, p: FloatArray, r: FloatArray, scaled: bool) -> FloatArray:
    n = p.shape[1]
    diff = theta[:n] - p
    d = np.maximum(np.linalg.norm(diff, axis=1), 1e-300)
    jx = -diff / d[:, None]
    return np.column_stack([jx, r]) if scaled else jx


def _grid_starts(
    p: FloatArray, r: FloatArray, interval: Interval | None, starts: int
) -> list[FloatArray]:
    """The ``starts`` best points of a coarse grid by median ``|s r - d|``, mutually apart."""
    n = p.shape[1]
    stride = max(1, math.ceil(r.size / GRID_RANGES))
    ps, rs = p[::stride], r[::stride]
    s_hi = interval[1] if interval else 1.0
    lo, hi = default_box(ps, rs * s_hi, rs.size // 4)
    pad = 0.1 * (hi - lo)
    per_axis = 33 if n == 2 else 13
    axes = [np.linspace(a - w, b + w, per_axis) for a, b, w in zip(lo, hi, pad, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n)
    d = np.linalg.norm(grid[:, None, :] - ps[None, :, :], axis=2)
    scales = np.linspace(interval[0], interval[1], 9) if interval else np.ones(1)
    cost = np.stack([np.median(np.abs(s * rs - d), axis=1) for s in scales], axis=1)
    best_s = np.argmin(cost, axis=1)
    best = cost[np.arange(grid.shape[0]), best_s]
    apart = 3.0 * np.max([ax[1] - ax[0] for ax in axes])
    chosen: list[FloatArray] = []
    for k in np.argsort(best, kind="stable"):
        if all(np.linalg.norm(grid[k] - c[:n]) > apart for c in chosen):
            s0 = [scales[best_s[k]]] if interval else []
            chosen.append(np.concatenate([grid[k], s0]))
        if len(chosen) == starts:
            break
    return chosen


def fit_beacon(
    beacon: BeaconData, scale_interval: Interval | None = (0.8, 1.2), starts: int = 3
) -> Fit:
    """A robust fit of ``(x, s)`` to one beacon's ranges, several starts.

    The best ``starts`` points of a coarse grid (over the default box of the
    ranges scaled by ``s_max`` with a quarter tolerated as outliers, 10 %
    wider, and 9 values of ``s``), by the median ``|s r - |x - p||``, each
    refined twice by ``scipy.optimize.least_squares`` (Cauchy loss, whose
    influence vanishes for gross outliers, ``f_scale`` the ``1.4826 MAD`` of the
    residuals at the current point, ``s`` bounded by ``scale_interval``); the
    start or refinement with the smallest median ``|residual|`` wins.  Without a
    scale interval ``s = 1`` is fixed.
    """
    from scipy.optimize import least_squares

    p, r = np.asarray(beacon.positions, dtype=np.float64), np.asarray(beacon.ranges)
    scaled = scale_interval is not None
    n = p.shape[1]
    lower = np.full(n + scaled, -np.inf)
    upper = np.full(n + scaled, np.inf)
    if scale_interval is not None:
        lower[n], upper[n] = scale_interval
    tiny = REL_FLOOR * max(float(np.max(r)), 1e-300)
    best: tuple[float, FloatArray] | None = None
    for start in _grid_starts(p, r, scale_interval, starts):
        theta = start
        for _ in range(2):
            res = _residuals(theta, p, r, scaled)
            f_scale = max(_MAD * float(np.median(np.abs(res - np.median(res)))), tiny)
            sol = least_squares(
                _residuals,
                theta,
                jac=_jacobian,
                bounds=(lower, upper),
                loss="cauchy",
                f_scale=f_scale,
                args=(p, r, scaled),
                x_scale="jac",
                max_nfev=200,
            )
            theta = np.asarray(sol.x, dtype=np.float64)
        for candidate in (start, theta):
            cost = float(np.median(np.abs(_residuals(candidate, p, r, scaled))))
            if best is None or cost < best[0]:
                best = (cost, candidate)
    if best is None:
        raise DataError(f"beacon {beacon.id!r}: no start to fit it from")
    theta = best[1]
    return Fit(
        tuple(float(v) for v in theta[:n]),
        float(theta[n]) if scaled else 1.0,
        _residuals(theta, p, r, scaled),
    )


def _band(
    residuals: FloatArray, ranges: FloatArray, source: str, scales: dict[str, float], what: str
) -> Band:
    centre, sigma = robust_spread(residuals)
    sigma_mad = mad_sigma(residuals)
    floor, q = band_floor(ranges)
    wanted = BAND_FACTOR * sigma + abs(centre)
    e = max(wanted, floor)
    if e == wanted:
        why = (
            f"E = {BAND_FACTOR:g} sigma + |centre| = {e:.3g}, "
            f"sigma = {sigma:.3g}, centre = {centre:.2g}"
        )
    else:
        limit = (
            f"the range resolution {q:.3g}" if floor == q else f"{REL_FLOOR:g} x the largest range"
        )
        why = f"E = {e:.3g}, floored at {limit} ({BAND_FACTOR:g} sigma + |centre| = {wanted:.3g})"
    how = f"{why} of {residuals.size} residuals s r - |x - p| {what}"
    return Band(e, sigma, centre, sigma_mad, floor, q, source, int(residuals.size), scales, how)


def band_from_fit(beacon: BeaconData, scale_interval: Interval | None = (0.8, 1.2)) -> Band:
    """The band from one beacon's own robust fit (:func:`fit_beacon`)."""
    fit = fit_beacon(beacon, scale_interval)
    what = f"at beacon {beacon.id}'s own robust fit" + (
        f" (s = {fit.s:.4g})" if scale_interval else ""
    )
    return _band(fit.residuals, beacon.ranges, "fit", {beacon.id: fit.s}, what)


def _fit_scale(d: FloatArray, r: FloatArray, interval: Interval) -> float:
    """The ``s`` in ``interval`` fitting ``s r = d`` robustly, from the median ``d / r``."""
    from scipy.optimize import least_squares

    ok = r > 0
    s0 = float(np.clip(np.median(d[ok] / r[ok]) if ok.any() else 1.0, *interval))
    f_scale = max(_MAD * float(np.median(np.abs(s0 * r - d))), REL_FLOOR * float(np.max(r)), 1e-300)
    s = s0
    # Soft-L1, then Cauchy (whose influence vanishes for gross outliers) from there.
    for loss in ("soft_l1", "cauchy"):
        sol = least_squares(
            lambda t: t[0] * r - d,
            [s],
            jac=lambda t: r[:, None].copy(),  # scipy 1.11 scales the Jacobian in place
            bounds=([interval[0]], [interval[1]]),
            loss=loss,
            f_scale=f_scale,
        )
        s = float(sol.x[0])
    return s


def band_from_surveyed(
    beacons: Sequence[BeaconData],
    truth: Mapping[str, Sequence[float]],
    scale_interval: Interval | None = (0.8, 1.2),
) -> Band:
    """The band from the beacons of ``beacons`` surveyed in ``truth``.

    Per surveyed beacon, ``d = |x - p|`` at its known ``x`` and ``s`` fitted
    (soft-L1, within ``scale_interval``; 1 without one); the spread is that of
    all their residuals ``s r - d`` pooled.

    Raises
    ------
    DataError
        If none of ``beacons`` is in ``truth``.
    """
    known = [b for b in beacons if b.id in truth]
    if not known:
        raise DataError("no surveyed beacon among the measured ones to choose the band from")
    residuals, ranges, scales = [], [], {}
    for b in known:
        d = np.linalg.norm(b.positions - np.asarray(truth[b.id], dtype=np.float64), axis=1)
        s = _fit_scale(d, b.ranges, scale_interval) if scale_interval else 1.0
        scales[b.id] = s
        residuals.append(s * b.ranges - d)
        ranges.append(b.ranges)
    what = f"at the surveyed beacon{'s' if len(known) > 1 else ''} {', '.join(scales)}"
    return _band(np.concatenate(residuals), np.concatenate(ranges), "surveyed", scales, what)
