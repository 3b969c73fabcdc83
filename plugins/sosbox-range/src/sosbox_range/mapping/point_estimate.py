"""A point estimate inside a certified box: a robust least-squares fit bounded by it.

Given a beacon's certified position box ``[lo, hi]`` and, for the scale model,
the certified interval ``[s_lo, s_hi]`` of the scale, the estimate minimises

    sum_i rho((s r_i - |x - p_i|) / E),   rho(z) = 2 (sqrt(1 + z^2) - 1)

(the soft-L1 loss with ``f_scale = E``) over ``x`` in the box and ``s`` in the
interval, from the box centre (``scipy.optimize.least_squares``, trust-region
reflective), then polished with the Cauchy loss ``rho(z) = log(1 + z^2)``
from that point: soft-L1's influence tends to a constant for large residuals,
so a quarter of gross outliers still moves it (1.4 m on a synthetic set where
the Cauchy polish stays 0.08 m off).  The box stays the guarantee; the estimate is one point of it
(never outside it, by the bounds) where most ranges agree best.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import ConfigError
from sosbox_range.io.measurements import BeaconData
from sosbox_range.mapping.band import REL_FLOOR, mad_sigma, robust_sigma

__all__ = ["PointEstimate", "estimate_in_box"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PointEstimate:
    """A point of the box and how well the ranges agree with it.

    Attributes
    ----------
    point
        The estimated position (inside the box).
    scale
        The estimated scale (inside the certified interval; 1.0 without one).
    spread
        The robust spread (:func:`~sosbox_range.mapping.band.robust_sigma`) of the
        residuals ``s r - |x - p|`` there.
    within
        How many ranges have ``|s r - |x - p|| <= E`` there.
    n
        How many ranges the beacon has.
    how
        One sentence for the report.
    """

    point: tuple[float, ...]
    scale: float
    spread: float
    within: int
    n: int
    how: str

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (a beacon's ``estimate``)."""
        return {
            "point": list(self.point),
            "scale": self.scale,
            "spread": self.spread,
            "within_band": self.within,
            "n": self.n,
            "how": self.how,
        }


def _bounds(lo: Sequence[float], hi: Sequence[float], what: str) -> tuple[FloatArray, FloatArray]:
    a, b = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1 or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ConfigError(f"{what}: corners must be finite and of the same length")
    if np.any(a > b):
        raise ConfigError(f"{what}: lo must be <= hi on every axis, got {a.tolist()}, {b.tolist()}")
    return a, b


def estimate_in_box(
    beacon: BeaconData,
    lo: Sequence[float],
    hi: Sequence[float],
    error_bound: float,
    scale_interval: tuple[float, float] | None = None,
) -> PointEstimate:
    """The robust fit of ``(x, s)`` bounded by the box ``[lo, hi]`` and ``scale_interval``.

    ``scale_interval`` None (the exact and bounded models) fixes ``s = 1``.  An
    axis of zero width is held at its value.  ``error_bound`` 0 (exact ranges)
    uses ``f_scale`` = the ``1.4826 MAD`` of the residuals at the centre (at
    least ``REL_FLOOR`` times the largest range).

    Raises
    ------
    ConfigError
        Corners of the wrong shape, not finite, or ``lo > hi`` somewhere.
    """
    from scipy.optimize import least_squares

    p = np.asarray(beacon.positions, dtype=np.float64)
    r = np.asarray(beacon.ranges, dtype=np.float64)
    box_lo, box_hi = _bounds(lo, hi, "box")
    if box_lo.size != p.shape[1]:
        raise ConfigError(f"box has {box_lo.size} axes, the beacon {p.shape[1]}")
    if scale_interval is not None:
        s_lo, s_hi = _bounds([scale_interval[0]], [scale_interval[1]], "scale interval")
        box_lo, box_hi = np.concatenate([box_lo, s_lo]), np.concatenate([box_hi, s_hi])
    n = p.shape[1]
    theta = (box_lo + box_hi) / 2
    free = box_hi > box_lo

    def full(t: FloatArray) -> FloatArray:
        out = theta.copy()
        out[free] = t
        return out

    def residuals(t: FloatArray) -> FloatArray:
        th = full(t)
        s = th[n] if scale_interval is not None else 1.0
        return np.asarray(s * r - np.linalg.norm(th[:n] - p, axis=1), dtype=np.float64)

    def jacobian(t: FloatArray) -> FloatArray:
        th = full(t)
        diff = th[:n] - p
        d = np.maximum(np.linalg.norm(diff, axis=1), 1e-300)
        cols = -diff / d[:, None]
        if scale_interval is not None:
            cols = np.column_stack([cols, r])
        return np.asarray(cols[:, free], dtype=np.float64)

    e = float(error_bound)
    f_scale = e if e > 0 else max(mad_sigma(residuals(theta[free])), REL_FLOOR * float(np.max(r)))
    f_scale = max(f_scale, 1e-300)
    if free.any():
        t = theta[free]
        # Soft-L1 from the centre, then Cauchy from there: its influence vanishes
        # for gross outliers, which still pull a soft-L1 fit with constant force.
        for loss in ("soft_l1", "cauchy"):
            sol = least_squares(
                residuals,
                t,
                jac=jacobian,
                bounds=(box_lo[free], box_hi[free]),
                loss=loss,
                f_scale=f_scale,
                x_scale="jac",
                max_nfev=200,
            )
            # The trust-region iterates stay feasible; the clip guards the last rounding.
            t = np.clip(np.asarray(sol.x, dtype=np.float64), box_lo[free], box_hi[free])
        theta = full(t)
    res = residuals(theta[free])
    within = int(np.count_nonzero(np.abs(res) <= e))
    spread = robust_sigma(res)
    s = float(theta[n]) if scale_interval is not None else 1.0
    how = (
        f"robust fit (soft-L1 then Cauchy, f_scale {f_scale:.3g}) inside the box"
        + (" and the s interval" if scale_interval is not None else "")
        + f": {within} of {r.size} ranges within E, residual spread {spread:.3g}"
    )
    return PointEstimate(tuple(float(v) for v in theta[:n]), s, spread, within, int(r.size), how)
