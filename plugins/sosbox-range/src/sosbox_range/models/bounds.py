"""The default initial box of a beacon, derived from its measurements.

The search must start from a box that contains every point the outlier budget
allows; this module computes the smallest such box that per-axis reasoning
gives, and checks that a beacon has enough measurements at all.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import DataError

__all__ = [
    "check_distinct_positions",
    "check_enough_measurements",
    "default_box",
    "min_measurements",
]

FloatArray = NDArray[np.float64]


def default_box(
    positions: FloatArray, ranges: FloatArray, budget: int, error_bound: float = 0.0
) -> tuple[FloatArray, FloatArray]:
    """A box containing every point consistent with all but ``budget`` measurements.

    With ``R_k = r_k + e`` and ``b = budget``, the box is, on every axis j,

        lo_j = the (b+1)-th largest  of  p_kj - R_k,
        hi_j = the (b+1)-th smallest of  p_kj + R_k,

    then widened to a cube about its centre (so that the quad split produces
    square leaves, whose hulls are compact) and by a margin relative to its
    own width (``1e-6``), so that the box does not depend on the unit of the
    data, plus 8 ulps of the largest magnitude involved and one more ulp
    outward: each of ``r_k + e``, ``p_kj +- R_k``, the centre, the half-width
    and ``centre +- half`` rounds by at most one ulp of that magnitude.

    Proof.  Let x satisfy measurement k, i.e. ``|x - p_k| = r_k`` (range
    model) or ``r_k - e <= |x - p_k| <= r_k + e`` (bounded error).  In both
    cases ``|x_j - p_kj| <= |x - p_k| <= R_k``, so ``p_kj - R_k <= x_j <= p_kj
    + R_k`` on every axis.  Let x satisfy a set S of at least ``N - b``
    measurements.  The ``b + 1`` measurements with the smallest ``p_kj + R_k``
    cannot all lie outside S (only ``b`` measurements do), so some k in S has
    ``p_kj + R_k <= hi_j``, hence ``x_j <= hi_j``; symmetrically ``x_j >=
    lo_j``.  The search discards a box only when more than b measurements are
    certified inconsistent with it, and a certificate never holds on a box
    containing a point that satisfies the measurement; so every box the search
    could keep meets the points x above, and starting from this box instead
    of all of R^n loses none of them.  (This is the q-relaxed intersection of
    the boxes ``[p_k - R_k, p_k + R_k]``: a high quantile of the ranges,
    exactly as high as the outlier budget requires.)

    If ``lo_j > hi_j`` on some axis, no point satisfies ``N - b`` measurements;
    the box then spans ``[hi_j, lo_j]`` and the search finds it empty.

    Parameters
    ----------
    positions
        ``(N, n)`` robot positions.
    ranges
        ``(N,)`` measured ranges.
    budget
        Number of measurements allowed to be outliers, ``0 <= b < N``.
    error_bound
        Half-width ``e >= 0`` of the bounded-error band (0: exact ranges).

    Returns
    -------
    lo, hi
        Corners of the box, ``hi > lo`` on every axis.
    """
    pos = np.asarray(positions, dtype=np.float64)
    radius = np.asarray(ranges, dtype=np.float64) + max(float(error_bound), 0.0)
    N = pos.shape[0]
    b = int(budget)
    if not 0 <= b < N:
        raise ValueError(f"budget must be in [0, {N}), got {b}")
    upper = np.sort(pos + radius[:, None], axis=0)[b]
    lower = -np.sort(-(pos - radius[:, None]), axis=0)[b]
    lo, hi = np.minimum(lower, upper), np.maximum(lower, upper)
    centre, half = (lo + hi) / 2, np.full(lo.shape, float(np.max(hi - lo)) / 2)
    lo, hi = centre - half, centre + half
    magnitude = np.max(np.abs(pos) + np.abs(radius)[:, None], axis=0)
    magnitude = np.maximum(magnitude, np.maximum(np.abs(lo), np.abs(hi)))
    margin = 1e-6 * (hi - lo) + 8 * np.spacing(magnitude)
    return np.nextafter(lo - margin, -np.inf), np.nextafter(hi + margin, np.inf)


def min_measurements(dim: int) -> int:
    """Measurements needed to pin a beacon down in ``dim`` dimensions: ``dim + 1``.

    In general position ``dim`` ranges leave two mirror points (one range: a
    circle or a sphere; two in 3D: a circle); one more range decides between
    them.  Fewer are refused as input rather than mapped to a meaningless box.
    """
    return dim + 1


def check_enough_measurements(beacon_id: str, n_measurements: int, budget: int, dim: int) -> None:
    """Raise DataError unless ``n - budget >= dim + 1`` measurements remain trusted."""
    need = min_measurements(dim)
    if n_measurements - budget < need:
        if budget:
            detail = (
                f"{n_measurements} measurements, {budget} of them tolerated as outliers, "
                f"leave {n_measurements - budget}"
            )
        else:
            detail = f"it has {n_measurements}"
        raise DataError(
            f"beacon {beacon_id!r}: too few measurements to bound it: {detail}; "
            f"at least {need} trusted ranges are needed in {dim}D"
        )


def check_distinct_positions(beacon_id: str, positions: FloatArray, dim: int) -> None:
    """Raise DataError unless the ranges come from at least ``dim + 1`` distinct positions.

    Ranges repeated from fewer positions leave a whole circle (or a sphere, or
    a circle in 3D) of candidates however many there are.
    """
    distinct = int(np.unique(np.asarray(positions, dtype=np.float64), axis=0).shape[0])
    need = min_measurements(dim)
    if distinct < need:
        raise DataError(
            f"beacon {beacon_id!r}: its ranges come from only {distinct} distinct robot "
            f"position(s); at least {need} are needed to bound it in {dim}D"
        )
