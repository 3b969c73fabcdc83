"""A point estimate of the robot inside an epoch's box: a robust fit bounded by the box.

Minimises ``sum rho((r_i - |x - p_i|) / b_i)`` over ``x`` in the box
(``r_i`` the range with the scale folded in), ``b_i`` the range's band
(``E`` plus its slack) and ``rho`` the soft-L1 loss, from the epoch's witness
point (else the box centre).  The estimate is a point, not a guarantee: the
box is.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox_range.localization.epochs import Epoch
from sosbox_range.models.range_models import BoundedError

__all__ = ["estimate_in_box"]

FloatArray = NDArray[np.float64]


def estimate_in_box(
    epoch: Epoch,
    model: BoundedError,
    lo: FloatArray,
    hi: FloatArray,
    start: tuple[float, ...] | None,
) -> tuple[float, ...]:
    """The robust fit of ``epoch``'s ranges within ``[lo, hi]``, as a point."""
    from scipy.optimize import least_squares

    dim = lo.size
    bands = np.maximum(model.error_bound + epoch.slack, 1e-9)
    x0 = np.clip(
        np.asarray(start if start is not None else (lo + hi) / 2, dtype=np.float64), lo, hi
    )
    if np.any(hi <= lo):
        return tuple(float(v) for v in x0)

    def residuals(x: FloatArray) -> FloatArray:
        d = np.linalg.norm(epoch.centres - x, axis=1)
        return np.asarray((epoch.ranges - d) / bands)

    fit = least_squares(residuals, x0, bounds=(lo, hi), loss="soft_l1", max_nfev=100)
    return tuple(float(v) for v in np.clip(fit.x[:dim], lo, hi))
