"""Standard range-only mapping baselines, for comparison with the sosbox boxes.

The reference paper compares its LMI-SoS boxes with three point estimators
(section 4.4, Figures 10-11); this module implements them, plus the robust
refinement the paper suggests at the end of that section:

========== ==================================================================
``trilat``  linear least-squares trilateration (Zhou, 2009)
``lm``      Levenberg-Marquardt on the range residuals, started from Trilat
``occgrid`` occupancy-grid voting with circle (sphere) intersections,
            in the spirit of Olson, Leonard and Teller (2006)
``robust``  robust nonlinear least squares (``soft_l1`` / ``huber`` loss)
            started from a given point, e.g. the centre of the sosbox box
========== ==================================================================

Every function is a pure function of ``positions`` (``(N, d)`` known robot
positions, ``d`` = 2 or 3) and ``ranges`` (``(N,)`` measured distances) and
returns a :class:`BaselineEstimate`: a point estimate, and a box for the one
method that has one (OccGrid: the winning cell).  None of them is guaranteed;
they are what sosbox is measured against.

Notation: beacon ``x`` in R^d, robot positions ``p_k``, ranges ``r_k``, and the
range model ``r_k = |x - p_k| + e_k``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sosbox_range.estimators.intersections import (
    circle_intersections,
    most_voted,
    sample_tuples,
    sphere_intersections,
)

__all__ = [
    "BASELINES",
    "BaselineEstimate",
    "circle_intersections",
    "levenberg_marquardt",
    "occupancy_grid",
    "robust_least_squares",
    "sphere_intersections",
    "trilaterate",
]

FloatArray = NDArray[np.float64]
RobustLoss = Literal["soft_l1", "huber", "cauchy", "arctan"]


@dataclass(frozen=True)
class BaselineEstimate:
    """The answer of one baseline for one beacon.

    Attributes
    ----------
    method
        Name of the method (``trilat``, ``lm``, ``occgrid``, ``robust-lm``).
    estimate
        ``(d,)`` point estimate of the beacon position.
    box
        ``(lo, hi)`` corners when the method returns a region (OccGrid: the
        winning cell), else None.  Not a guarantee.
    info
        Method diagnostics (rank, solver status, votes, ...), JSON-ready.
    """

    method: str
    estimate: FloatArray
    box: tuple[FloatArray, FloatArray] | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def error(self, truth: ArrayLike) -> float:
        """Euclidean distance ``|estimate - truth|`` in metres."""
        return float(np.linalg.norm(self.estimate - np.asarray(truth, dtype=np.float64)))


def _check(positions: ArrayLike, ranges: ArrayLike, need: int) -> tuple[FloatArray, FloatArray]:
    """Validated float copies of ``positions`` ``(N, d)`` and ``ranges`` ``(N,)``."""
    p = np.asarray(positions, dtype=np.float64)
    r = np.asarray(ranges, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"positions must have shape (N, 2) or (N, 3), got {p.shape}")
    if r.shape != (p.shape[0],):
        raise ValueError(f"ranges must have shape ({p.shape[0]},), got {r.shape}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(r))):
        raise ValueError("positions and ranges must be finite")
    if p.shape[0] < need:
        raise ValueError(f"at least {need} measurements are needed, got {p.shape[0]}")
    return p, r


# --------------------------------------------------------------------------- Trilat


def trilaterate(positions: ArrayLike, ranges: ArrayLike) -> BaselineEstimate:
    """Linear least-squares trilateration.

    Squaring the range model gives, for every measurement,

    .. math::  r_k^2 = |x|^2 - 2 p_k^T x + |p_k|^2,

    which is *linear* in ``(x, s)`` with the extra unknown ``s = |x|^2``:

    .. math::  [-2 p_k^T,\\ 1] (x, s)^T = r_k^2 - |p_k|^2 .

    Least squares over ``(x, s)`` (ignoring the coupling ``s = |x|^2``) is, by
    the Frisch-Waugh-Lovell theorem, the same as eliminating ``s`` by
    subtracting the mean equation, so we solve the centred system

    .. math::  -2 (p_k - \\bar p)^T x = (r_k^2 - \\overline{r^2})
               - (|p_k|^2 - \\overline{|p|^2})

    with ``numpy.linalg.lstsq``, in coordinates translated to the mean robot
    position (better conditioned; the translation is undone at the end).  With
    exact ranges and robot positions not all on one line (2D) or plane (3D)
    the answer is exact.  If they are, the system is rank deficient (mirror
    ambiguity) and ``lstsq`` returns the minimum-norm solution, i.e. the point
    on the line/plane of the robot positions; ``info["rank"] < d`` says so.

    Parameters
    ----------
    positions
        ``(N, d)`` robot positions, ``N >= d + 1``.
    ranges
        ``(N,)`` measured ranges.

    Returns
    -------
    BaselineEstimate
        ``method="trilat"``, no box; ``info`` has ``rank`` and ``rms`` (root
        mean square of the range residuals ``|x - p_k| - r_k``).
    """
    p, r = _check(positions, ranges, need=3)
    d = p.shape[1]
    if p.shape[0] < d + 1:
        raise ValueError(f"at least {d + 1} measurements are needed in {d}D, got {p.shape[0]}")
    origin = p.mean(axis=0)
    q = p - origin
    sq = np.einsum("ij,ij->i", q, q)
    A = -2.0 * (q - q.mean(axis=0))
    b = (r**2 - np.mean(r**2)) - (sq - sq.mean())
    sol, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
    x = sol + origin
    return BaselineEstimate("trilat", x, None, {"rank": int(rank), "rms": _rms(p, r, x)})


def _rms(p: FloatArray, r: FloatArray, x: FloatArray) -> float:
    """Root mean square of the range residuals ``|x - p_k| - r_k``."""
    return float(np.sqrt(np.mean((np.linalg.norm(p - x, axis=1) - r) ** 2)))


# --------------------------------------------------------------------------- LM


def _residuals(p: FloatArray, r: FloatArray) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """Range residuals ``f_k(x) = |x - p_k| - r_k`` and their Jacobian ``(x - p_k)^T/|x - p_k|``."""

    def fun(x: FloatArray) -> FloatArray:
        return np.linalg.norm(p - x, axis=1) - r  # type: ignore[no-any-return]

    def jac(x: FloatArray) -> FloatArray:
        diff = x - p
        dist = np.linalg.norm(diff, axis=1)
        return diff / np.maximum(dist, 1e-12)[:, None]  # type: ignore[no-any-return]

    return fun, jac


def levenberg_marquardt(
    positions: ArrayLike,
    ranges: ArrayLike,
    x0: ArrayLike | None = None,
    *,
    max_nfev: int | None = None,
) -> BaselineEstimate:
    """Levenberg-Marquardt refinement of the range residuals.

    Minimises the non-linear least-squares cost

    .. math::  F(x) = \\tfrac12 \\sum_k (|x - p_k| - r_k)^2

    with ``scipy.optimize.least_squares(method="lm")`` (MINPACK), using the
    analytic Jacobian ``J_k = (x - p_k)^T / |x - p_k|``.  Started from
    :func:`trilaterate` unless ``x0`` is given.  LM converges to the local
    minimum nearest (in the LM sense) to the start: with outliers, a wrong
    Trilat start gives a wrong answer (the paper's Figure 11).

    Parameters
    ----------
    positions, ranges
        ``(N, d)`` robot positions and ``(N,)`` ranges, ``N >= d + 1``.
    x0
        Start point; default the Trilat estimate.
    max_nfev
        Cap on function evaluations (default: scipy's, ``100 * (d + 1)``).

    Returns
    -------
    BaselineEstimate
        ``method="lm"``, no box; ``info`` has ``x0``, ``status``, ``nfev``,
        ``success`` and ``rms``.
    """
    p, r = _check(positions, ranges, need=3)
    start = trilaterate(p, r).estimate if x0 is None else np.asarray(x0, dtype=np.float64)
    fun, jac = _residuals(p, r)
    from scipy.optimize import least_squares  # about 0.3 s to import: only when used

    sol = least_squares(fun, start, jac=jac, method="lm", max_nfev=max_nfev)
    x = np.asarray(sol.x, dtype=np.float64)
    info = {
        "x0": start.tolist(),
        "status": int(sol.status),
        "nfev": int(sol.nfev),
        "success": bool(sol.success),
        "rms": _rms(p, r, x),
    }
    return BaselineEstimate("lm", x, None, info)


# --------------------------------------------------------------------------- robust LM


def robust_least_squares(
    positions: ArrayLike,
    ranges: ArrayLike,
    x0: ArrayLike,
    *,
    loss: RobustLoss = "soft_l1",
    f_scale: float = 0.5,
    max_nfev: int | None = None,
) -> BaselineEstimate:
    """Robust non-linear least squares on the range residuals, from a given start.

    Minimises

    .. math::  F(x) = \\tfrac12 \\sum_k c^2 \\rho\\big((|x - p_k| - r_k)^2 / c^2\\big)

    with ``c = f_scale`` and a robust ``rho``: ``soft_l1``
    ``rho(z) = 2(sqrt(1 + z) - 1)`` or ``huber`` ``rho(z) = z`` for ``z <= 1``,
    ``2 sqrt(z) - 1`` above.  Both grow like ``|residual|`` for residuals much
    larger than ``c``, so a gross outlier pulls with a bounded force instead of
    one growing with its size; from a start inside the basin of the true
    position (e.g. the centre of a sosbox box) the inliers win.  The cost is
    not convex: from a bad start it can still go wrong.  Solved with
    ``scipy.optimize.least_squares(method="trf")`` (``"lm"`` supports only the
    plain quadratic loss).

    Parameters
    ----------
    positions, ranges
        ``(N, d)`` robot positions and ``(N,)`` ranges.
    x0
        ``(d,)`` start point (for the paper's suggestion: the sosbox box centre).
    loss
        ``"soft_l1"`` (default), ``"huber"``, ``"cauchy"`` or ``"arctan"``.
    f_scale
        ``c`` in metres: residuals above it count as outliers-in-the-making.
    max_nfev
        Cap on function evaluations (default: scipy's).

    Returns
    -------
    BaselineEstimate
        ``method="robust-lm"``, no box; ``info`` has ``x0``, ``loss``,
        ``f_scale``, ``status``, ``nfev``, ``success`` and ``rms``.
    """
    p, r = _check(positions, ranges, need=3)
    start = np.asarray(x0, dtype=np.float64)
    if start.shape != (p.shape[1],):
        raise ValueError(f"x0 must have shape ({p.shape[1]},), got {start.shape}")
    if not f_scale > 0:
        raise ValueError(f"f_scale must be > 0, got {f_scale!r}")
    fun, jac = _residuals(p, r)
    from scipy.optimize import least_squares

    sol = least_squares(
        fun, start, jac=jac, method="trf", loss=loss, f_scale=f_scale, max_nfev=max_nfev
    )
    x = np.asarray(sol.x, dtype=np.float64)
    info = {
        "x0": start.tolist(),
        "loss": loss,
        "f_scale": float(f_scale),
        "status": int(sol.status),
        "nfev": int(sol.nfev),
        "success": bool(sol.success),
        "rms": _rms(p, r, x),
    }
    return BaselineEstimate("robust-lm", x, None, info)


# --------------------------------------------------------------------------- OccGrid


def occupancy_grid(
    positions: ArrayLike,
    ranges: ArrayLike,
    *,
    cell: float = 0.5,
    max_pairs: int = 20_000,
    seed: int = 0,
    min_baseline: float = 0.0,
    origin: ArrayLike | None = None,
) -> BaselineEstimate:
    """Occupancy-grid voting (after Olson, Leonard and Teller, 2006).

    2D: every pair of measurements ``(k, l)`` defines two circles
    ``|x - p_k| = r_k`` and ``|x - p_l| = r_l``; their (up to two)
    intersection points (:func:`circle_intersections`) each cast one vote for
    the grid cell containing them.  The true beacon lies on every inlier
    circle, so it collects a vote from every inlier pair, whereas the mirror
    points and the points produced by outliers scatter.  The estimate is the
    centre of the cell with the most votes; its box is that cell.

    3D (a documented generalisation): two spheres meet in a circle, not in
    points, so *triples* of measurements vote, each with the (up to two)
    common points of three spheres (:func:`sphere_intersections`).

    The grid is sparse and unbounded: cell ``c = floor((x - origin) / cell)``,
    counted with ``numpy.unique``, so no extent is needed.  Ties go to the
    lexicographically smallest cell index (deterministic).  With ``N``
    measurements, all ``C(N, 2)`` pairs (``C(N, 3)`` triples) are used when
    there are at most ``max_pairs`` of them; otherwise ``max_pairs`` random
    ones drawn with ``seed`` (see ``sample_tuples``): deterministic.

    Parameters
    ----------
    positions, ranges
        ``(N, d)`` robot positions and ``(N,)`` ranges.
    cell
        Cell edge length in metres.
    max_pairs
        Cap on the number of voting pairs (triples in 3D).
    seed
        Seed of the pair sampling.
    min_baseline
        Pairs whose robot positions are closer than this (metres) do not vote
        (with noise, nearly concentric circles meet far from the beacon).
    origin
        Corner of cell ``(0, ..., 0)``; default the origin of the coordinates.

    Returns
    -------
    BaselineEstimate
        ``method="occgrid"``, ``box`` = the winning cell; ``info`` has
        ``votes`` (of the winner), ``voters`` (pairs/triples used),
        ``points`` (intersection points cast) and ``cell``.

    Raises
    ------
    ValueError
        If no pair (triple) of measurements intersects.
    """
    p, r = _check(positions, ranges, need=3)
    d = p.shape[1]
    if not cell > 0:
        raise ValueError(f"cell must be > 0, got {cell!r}")
    if max_pairs < 1:
        raise ValueError(f"max_pairs must be >= 1, got {max_pairs!r}")
    o = np.zeros(d) if origin is None else np.asarray(origin, dtype=np.float64)
    idx = sample_tuples(p.shape[0], d, int(max_pairs), int(seed))
    baseline = max(float(min_baseline), 1e-9)
    if d == 2:
        pts = circle_intersections(p[idx[:, 0]], r[idx[:, 0]], p[idx[:, 1]], r[idx[:, 1]], baseline)
    else:
        i, j, k = idx[:, 0], idx[:, 1], idx[:, 2]
        pts = sphere_intersections(p[i], r[i], p[j], r[j], p[k], r[k], baseline)
    if pts.shape[0] == 0:
        raise ValueError("no pair of measurements intersects: occupancy grid has no votes")
    cells = np.floor((pts - o) / cell).astype(np.int64)
    best_cell, votes = most_voted(cells)
    lo = o + best_cell * cell
    hi = lo + cell
    info = {
        "votes": votes,
        "voters": int(idx.shape[0]),
        "points": int(pts.shape[0]),
        "cell": float(cell),
    }
    return BaselineEstimate("occgrid", (lo + hi) / 2.0, (lo, hi), info)


#: Method name -> function ``(positions, ranges, **kwargs) -> BaselineEstimate``.
#: ``robust-lm`` needs a start point ``x0``.
BASELINES: dict[str, Callable[..., BaselineEstimate]] = {
    "trilat": trilaterate,
    "lm": levenberg_marquardt,
    "occgrid": occupancy_grid,
    "robust-lm": robust_least_squares,
}
