"""The baselines with an unknown range scale ``s``: ``s r_k = |x - p_k| + e_k``.

Each fits ``s`` together with the position, within ``scale_interval = [lo,
hi]`` (the scale model's interval, or a calibration's), and reports it in
``info["scale"]``:

============ ================================================================
``trilat``   ``|x - p|^2 = s^2 r^2`` is linear in ``(x, |x|^2, s^2)``
``lm``       Levenberg-Marquardt over ``(x, s)``, bounded if ``s`` leaves
``robust``   robust least squares over ``(x, s)``, ``s`` bounded
``occgrid``  the occupancy grid voted for each ``s`` of a grid over the
             interval, the ``s`` with the most votes kept
============ ================================================================

None is guaranteed; they are what sosbox's scale model is measured against.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sosbox_range.estimators.baselines import (
    BaselineEstimate,
    FloatArray,
    RobustLoss,
    _check,
    occupancy_grid,
    trilaterate,
)

__all__ = [
    "DEFAULT_SCALE_STEP",
    "levenberg_marquardt_scaled",
    "occupancy_grid_scaled",
    "robust_least_squares_scaled",
    "trilaterate_scaled",
]

#: The step of OccGrid's grid over ``s``.
DEFAULT_SCALE_STEP = 0.005


def _interval(scale_interval: tuple[float, float]) -> tuple[float, float]:
    lo, hi = (float(v) for v in scale_interval)
    if not 0 < lo <= hi or not np.isfinite(hi):
        raise ValueError(f"scale_interval must satisfy 0 < lo <= hi, got {scale_interval!r}")
    return lo, hi


def _rms(p: FloatArray, r: FloatArray, x: FloatArray, s: float) -> float:
    """Root mean square of ``|x - p_k| - s r_k``."""
    return float(np.sqrt(np.mean((np.linalg.norm(p - x, axis=1) - s * r) ** 2)))


def _scale_info(s: float, interval: tuple[float, float], how: str) -> dict[str, Any]:
    return {"value": float(s), "interval": list(interval), "how": how}


def trilaterate_scaled(
    positions: ArrayLike, ranges: ArrayLike, scale_interval: tuple[float, float]
) -> BaselineEstimate:
    """Linear trilateration with an unknown scale.

    ``|x - p_k|^2 = s^2 r_k^2`` reads ``|x|^2 - 2 p_k^T x - t r_k^2 = -|p_k|^2``,
    linear in ``(x, w = |x|^2, t = s^2)``; subtracting the mean equation
    eliminates ``w`` (as :func:`~sosbox_range.estimators.baselines.trilaterate`)::

        -2 (p_k - p_bar)^T x - (r_k^2 - mean r^2) t = -(|p_k|^2 - mean |p|^2)

    solved by least squares in coordinates centred on the mean robot position.
    ``s = sqrt(t)``; if that is not in ``scale_interval`` (or ``t <= 0``) ``s``
    is clipped to it and ``x`` re-solved by plain trilateration of ``s r``.
    Exact for exact ranges when the robot positions are not on one circle
    (sphere) around the beacon, nor on one line (plane).

    Returns
    -------
    BaselineEstimate
        ``method="trilat"``; ``info``: ``rank``, ``rms`` (of ``|x - p_k| - s
        r_k``), ``scale`` (``value``, ``interval``, ``how``: fitted or clipped).
    """
    p, r = _check(positions, ranges, need=3)
    lo, hi = _interval(scale_interval)
    d = p.shape[1]
    if p.shape[0] < d + 2:
        raise ValueError(f"at least {d + 2} measurements are needed in {d}D, got {p.shape[0]}")
    origin = p.mean(axis=0)
    q = p - origin
    sq = np.einsum("ij,ij->i", q, q)
    r2 = r**2
    A = np.column_stack([-2.0 * (q - q.mean(axis=0)), -(r2 - r2.mean())])
    b = -(sq - sq.mean())
    sol, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
    t = float(sol[d])
    s = float(np.sqrt(t)) if t > 0 else lo
    x = sol[:d] + origin
    how = "fitted"
    if not lo <= s <= hi or t <= 0:
        s, how = float(np.clip(s, lo, hi)), "clipped to the interval"
        x = trilaterate(p, s * r).estimate
    info = {"rank": int(rank), "rms": _rms(p, r, x, s), "scale": _scale_info(s, (lo, hi), how)}
    return BaselineEstimate("trilat", x, None, info)


def _residuals(p: FloatArray, r: FloatArray) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """``f_k(x, s) = |x - p_k| - s r_k`` and its Jacobian ``[(x - p_k)^T / |x - p_k|, -r_k]``."""
    d = p.shape[1]

    def fun(z: FloatArray) -> FloatArray:
        return np.linalg.norm(p - z[:d], axis=1) - z[d] * r  # type: ignore[no-any-return]

    def jac(z: FloatArray) -> FloatArray:
        diff = z[:d] - p
        dist = np.maximum(np.linalg.norm(diff, axis=1), 1e-12)
        return np.column_stack([diff / dist[:, None], -r])

    return fun, jac


def _bounds(d: int, lo: float, hi: float) -> tuple[FloatArray, FloatArray]:
    return np.r_[np.full(d, -np.inf), lo], np.r_[np.full(d, np.inf), hi]


def _fit_info(sol: Any, start: FloatArray) -> dict[str, Any]:
    return {
        "x0": start.tolist(),
        "status": int(sol.status),
        "nfev": int(sol.nfev),
        "success": bool(sol.success),
    }


def levenberg_marquardt_scaled(
    positions: ArrayLike,
    ranges: ArrayLike,
    scale_interval: tuple[float, float],
    x0: ArrayLike | None = None,
    *,
    max_nfev: int | None = None,
) -> BaselineEstimate:
    """Levenberg-Marquardt over ``(x, s)``: ``min 1/2 sum_k (|x - p_k| - s r_k)^2``.

    Started from :func:`trilaterate_scaled` (``x0``: the position given, ``s``
    Trilat's).  MINPACK's LM has no bounds: when its ``s`` leaves
    ``scale_interval`` the fit is redone from the clipped point with the
    bounded trust-region solver (``info["solver"]``: ``lm`` or ``trf``).

    Returns
    -------
    BaselineEstimate
        ``method="lm"``; ``info``: ``x0``, ``status``, ``nfev``, ``success``,
        ``solver``, ``rms``, ``scale``.
    """
    from scipy.optimize import least_squares

    p, r = _check(positions, ranges, need=3)
    lo, hi = _interval(scale_interval)
    d = p.shape[1]
    first = trilaterate_scaled(p, r, (lo, hi))
    x_start = first.estimate if x0 is None else np.asarray(x0, dtype=np.float64)
    start = np.r_[x_start, first.info["scale"]["value"]]
    fun, jac = _residuals(p, r)
    sol, solver = least_squares(fun, start, jac=jac, method="lm", max_nfev=max_nfev), "lm"
    if not lo <= sol.x[d] <= hi:
        inside = np.r_[sol.x[:d], np.clip(sol.x[d], lo, hi)]
        sol = least_squares(
            fun, inside, jac=jac, method="trf", bounds=_bounds(d, lo, hi), max_nfev=max_nfev
        )
        solver = "trf"
    x, s = np.asarray(sol.x[:d], dtype=np.float64), float(sol.x[d])
    info = {**_fit_info(sol, x_start), "solver": solver, "rms": _rms(p, r, x, s)}
    info["scale"] = _scale_info(s, (lo, hi), "fitted")
    return BaselineEstimate("lm", x, None, info)


def robust_least_squares_scaled(
    positions: ArrayLike,
    ranges: ArrayLike,
    x0: ArrayLike,
    scale_interval: tuple[float, float],
    *,
    loss: RobustLoss = "soft_l1",
    f_scale: float = 0.5,
    max_nfev: int | None = None,
) -> BaselineEstimate:
    """Robust least squares over ``(x, s)``, ``s`` bounded to ``scale_interval``.

    The cost of :func:`~sosbox_range.estimators.baselines.robust_least_squares`
    with the residuals ``|x - p_k| - s r_k``, from ``(x0, s0)``: ``s0 = sum d_k
    r_k / sum r_k^2`` (``d_k = |x0 - p_k|``, the least-squares scale at ``x0``)
    clipped to the interval.

    Returns
    -------
    BaselineEstimate
        ``method="robust-lm"``; ``info``: ``x0``, ``loss``, ``f_scale``,
        ``status``, ``nfev``, ``success``, ``rms``, ``scale``.
    """
    from scipy.optimize import least_squares

    p, r = _check(positions, ranges, need=3)
    lo, hi = _interval(scale_interval)
    d = p.shape[1]
    x_start = np.asarray(x0, dtype=np.float64)
    if x_start.shape != (d,):
        raise ValueError(f"x0 must have shape ({d},), got {x_start.shape}")
    if not f_scale > 0:
        raise ValueError(f"f_scale must be > 0, got {f_scale!r}")
    dist = np.linalg.norm(p - x_start, axis=1)
    s0 = float(np.sum(dist * r) / np.sum(r**2)) if np.any(r > 0) else lo
    start = np.r_[x_start, np.clip(s0, lo, hi)]
    fun, jac = _residuals(p, r)
    sol = least_squares(
        fun,
        start,
        jac=jac,
        method="trf",
        loss=loss,
        f_scale=f_scale,
        bounds=_bounds(d, lo, hi),
        max_nfev=max_nfev,
    )
    x, s = np.asarray(sol.x[:d], dtype=np.float64), float(sol.x[d])
    info = {**_fit_info(sol, x_start), "loss": loss, "f_scale": float(f_scale)}
    info["rms"] = _rms(p, r, x, s)
    info["scale"] = _scale_info(s, (lo, hi), "fitted")
    return BaselineEstimate("robust-lm", x, None, info)


def _grid(lo: float, hi: float, step: float) -> FloatArray:
    """``lo, lo + h, ..., hi`` evenly spaced, ``h <= step``."""
    return np.linspace(lo, hi, int(np.ceil((hi - lo) / step - 1e-9)) + 1)


def _vote(
    p: FloatArray, r: FloatArray, scales: FloatArray, options: dict[str, Any]
) -> tuple[float, BaselineEstimate | None]:
    """The scale of ``scales`` whose OccGrid has the most votes (the first on a tie)."""
    best: BaselineEstimate | None = None
    best_s = float(scales[0])
    for s in scales:
        try:
            found = occupancy_grid(p, s * r, **options)
        except ValueError:
            continue
        if best is None or found.info["votes"] > best.info["votes"]:
            best, best_s = found, float(s)
    return best_s, best


def occupancy_grid_scaled(
    positions: ArrayLike,
    ranges: ArrayLike,
    scale_interval: tuple[float, float],
    *,
    scale_step: float = DEFAULT_SCALE_STEP,
    **options: Any,
) -> BaselineEstimate:
    """OccGrid over a grid of scales: the votes of ``s r`` for each ``s``, the most kept.

    Coarse to fine: the scales ``lo, ..., hi`` at ``4 scale_step``, then those
    at ``scale_step`` within one coarse step of the best (both grids evenly
    spaced, ends included).  Every ``s`` votes with the same pairs
    (``seed``), so the counts compare; ties go to the smallest ``s``; a vote
    peak narrower than the coarse step can be missed.  ``options``: those of
    :func:`~sosbox_range.estimators.baselines.occupancy_grid`.

    Raises
    ------
    ValueError
        If no pair of measurements intersects at any ``s``.
    """
    p, r = _check(positions, ranges, need=3)
    lo, hi = _interval(scale_interval)
    if not scale_step > 0:
        raise ValueError(f"scale_step must be > 0, got {scale_step!r}")
    coarse = _grid(lo, hi, 4 * scale_step)
    s, best = _vote(p, r, coarse, options)
    if best is None:
        raise ValueError("no pair of measurements intersects at any scale: no votes")
    h = float(coarse[1] - coarse[0]) if coarse.size > 1 else 0.0
    fine = _grid(max(lo, s - h), min(hi, s + h), scale_step)
    s_fine, found = _vote(p, r, fine, options)
    if found is not None and found.info["votes"] > best.info["votes"]:
        s, best = s_fine, found
    info = {**best.info, "scale": _scale_info(s, (lo, hi), "fitted")}
    info["scale"]["tried"] = int(coarse.size + fine.size)
    return BaselineEstimate("occgrid", best.estimate, best.box, info)
