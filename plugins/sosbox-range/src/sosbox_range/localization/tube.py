"""The tube contraction: each epoch's box intersected with its neighbours', moved by the motion.

If the robot is in ``B_j`` at ``t_j`` and moves at most ``m(t_j, t_k)`` until
``t_k``, it is in ``B_j`` widened by ``m`` on every axis (a superset of the
Minkowski sum with the disc of radius ``m``) at ``t_k``: so ``B_k`` may be
replaced by ``B_k`` intersected with it.  A forward pass (each box with its
predecessor's) and a backward pass (with its successor's) are repeated until
no box shrinks by more than ``tol`` (relative), the interval contraction of
a tube.  Every step only removes positions the assumptions exclude, so a
box that held the truth still holds it.  An empty intersection proves that
some epoch's assumptions fail (its truth violated more ranges than its
budget, or the motion bound): that epoch keeps its own box and is marked
``contradicted``; nothing is contracted across it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from sosbox_range.localization.motion import MotionBound

__all__ = ["contract_tube"]

FloatArray = NDArray[np.float64]


def contract_tube(
    times: Sequence[float] | FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    motion: MotionBound,
    max_sweeps: int = 20,
    tol: float = 1e-9,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], int]:
    """The contracted boxes ``(lo, hi)``, the epochs that contradicted a neighbour, the sweeps.

    ``lo``/``hi`` are ``(n, dim)``, NaN rows for epochs without a box of
    their own: they start as the whole plane and get their neighbours'
    boxes moved by the motion (an epoch with too few ranges still gets a box).
    """
    t = np.asarray(times, dtype=np.float64)
    lo, hi = np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)
    n = t.size
    missing = np.isnan(lo).any(axis=1) | np.isnan(hi).any(axis=1)
    lo[missing], hi[missing] = -np.inf, np.inf
    step = np.array(
        [float(motion.radius(float(t[k]), np.array([t[k + 1]]))[0]) for k in range(n - 1)]
    )
    contradicted = np.zeros(n, dtype=bool)
    sweeps = 0
    while sweeps < max_sweeps:
        sweeps += 1
        before = hi - lo
        for order in (range(1, n), range(n - 2, -1, -1)):
            for k in order:
                j = k - 1 if order.step == 1 else k + 1
                if contradicted[k] or contradicted[j]:
                    continue
                m = step[min(j, k)]
                new_lo = np.maximum(lo[k], np.nextafter(lo[j] - m, -np.inf))
                new_hi = np.minimum(hi[k], np.nextafter(hi[j] + m, np.inf))
                if np.any(new_lo > new_hi):
                    contradicted[k] = True
                    continue
                lo[k], hi[k] = new_lo, new_hi
        with np.errstate(invalid="ignore"):
            change = np.abs(before - (hi - lo)) / np.maximum(before, 1e-300)
        change[np.isinf(before) & np.isinf(hi - lo)] = 0.0
        change[np.isinf(before) & np.isfinite(hi - lo)] = 1.0
        shrink = float(np.nanmax(change, initial=0.0))
        if not shrink > tol:
            break
    unbounded = ~np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)
    lo[unbounded], hi[unbounded] = np.nan, np.nan
    return lo, hi, contradicted, sweeps
