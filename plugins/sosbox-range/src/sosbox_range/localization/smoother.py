"""The estimate path: a robust least-squares fit of every epoch's position at once, inside the tube.

The certified boxes are the guarantee; the estimates are points, and fitting
each epoch alone ignores what the odometry says about its neighbours.  The
smoother minimises, over the positions ``x_k`` of all epochs, each ``x_k``
bounded by its (contracted) box,

    sum_j rho((r_j - |x_k(j) - p_j|) / sigma_j) + sum_k ((|x_{k+1} - x_k| - L_k) / tau_k)^2,

``k(j)`` the epoch nearest range ``j`` in time, ``sigma_j = E / 2 + m`` (the
band is about two standard deviations; ``m`` the motion bound from the
range's time to its epoch), ``L_k`` the odometry's expected distance between
epochs ``k`` and ``k + 1`` (its path length times the chord factor of the
turn it saw, when it has headings) and ``tau_k = (a L + b) / 2`` from the
odometry's error model.  Only the estimate sees a heading, as a turn between
nearby epochs; the boxes never do.
``rho`` is the soft-L1 loss (scale 2 sigma, on every term, the odometry's too):
gross outliers pull little.
Without odometry (a speed bound) only the range terms remain, each epoch
coupled to no other: the smoother is then not used.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_EVALUATIONS", "smooth_path"]

FloatArray = NDArray[np.float64]

#: Evaluations of the residuals the fit may take (its cost cap: ~2 ms per epoch on Plaza1).
MAX_EVALUATIONS = 200


def smooth_path(
    start: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    ranges: tuple[FloatArray, FloatArray, NDArray[np.int64], FloatArray],
    steps: FloatArray,
    step_sigma: FloatArray,
) -> FloatArray:
    """The smoothed ``(n, dim)`` positions, each inside ``[lo_k, hi_k]``.

    ``ranges`` is ``(r, p, k, sigma)``: each range, its beacon, its epoch and
    its standard deviation; ``steps`` the ``n - 1`` odometry distances
    between consecutive epochs and ``step_sigma`` theirs.
    """
    from scipy.optimize import least_squares
    from scipy.sparse import coo_matrix

    r, p, epoch_of, sigma = ranges
    n, dim = start.shape

    def residuals(z: FloatArray) -> FloatArray:
        x = z.reshape(n, dim)
        d = np.linalg.norm(x[epoch_of] - p, axis=1)
        step = np.linalg.norm(x[1:] - x[:-1], axis=1)
        return np.concatenate([(r - d) / sigma, (step - steps) / step_sigma])

    m = r.size
    axis = np.arange(dim)
    range_rows = np.repeat(np.arange(m), dim)
    range_cols = (epoch_of[:, None] * dim + axis).ravel()
    k = np.arange(n - 1)
    step_rows = np.repeat(m + k, 2 * dim)
    step_cols = np.concatenate([k[:, None] * dim + axis, (k[:, None] + 1) * dim + axis], axis=1)
    rows = np.concatenate([range_rows, step_rows])
    cols = np.concatenate([range_cols, step_cols.ravel()])
    pattern = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(m + n - 1, n * dim))
    width = np.maximum(hi - lo, 0.0)
    lower, upper = lo.ravel(), hi.ravel()
    flat = (width == 0).ravel()
    upper = np.where(flat, np.nextafter(upper, np.inf), upper)  # least_squares needs lo < hi
    x0 = np.clip(start.ravel(), lower, upper)
    fit = least_squares(
        residuals,
        x0,
        jac_sparsity=pattern,
        bounds=(lower, upper),
        loss="soft_l1",
        f_scale=2.0,
        x_scale="jac",
        max_nfev=MAX_EVALUATIONS,
    )
    return np.asarray(np.clip(fit.x.reshape(n, dim), lo, hi), dtype=np.float64)
