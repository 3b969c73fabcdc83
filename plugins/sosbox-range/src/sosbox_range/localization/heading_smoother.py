"""The estimate path with the heading: a robust least-squares fit of every epoch's pose at once.

The boxes are the guarantee; the estimates are points.  With the heading
model (:mod:`~sosbox_range.localization.relative_odometry`) the smoother
fits the poses ``(x_k, theta_k)`` of all epochs, each ``x_k`` bounded by its
(contracted) box, minimising

    sum_j rho((r_j - |x_k + R(theta_k) Delta_kj - p_j|) / sigma_j)
      + sum_k rho(|R(-theta_k) (x_{k+1} - x_k) - Delta_k| / tau_k)
      + sum_k rho(wrap(theta_{k+1} - theta_k - phi_k) / kappa_k),

``k = k(j)`` the epoch nearest range ``j`` in time, ``Delta_kj`` the
odometry's displacement from it to the range's time (robot frame),
``sigma_j = (E + e_kj) / 2`` (the band is about two standard deviations,
``e_kj`` the displacement's error bound plus the beacon's and the scale's
slack), ``Delta_k`` and ``phi_k`` the odometry's displacement and heading
change between consecutive epochs, ``tau_k = e_k / 2`` and ``kappa_k = (k_turn
|phi_k| + w dt) / 2 + 0.005`` rad from the heading model's error terms.
``rho`` is the soft-L1 loss (scale 2, on every term).  The headings start
from each epoch's best rotation of the odometry's displacements onto the
starting positions of its neighbours (a Procrustes angle).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox_range.localization.relative_odometry import RelativeOdometry

__all__ = ["HEADING_FLOOR_RAD", "MAX_ITERATIONS", "SCALE", "smooth_poses", "start_headings"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Iterations of the fit (Levenberg-Marquardt steps, accepted or not).
MAX_ITERATIONS = 50
#: The relative decrease of the cost below which the fit stops.
TOLERANCE = 1e-6
#: The soft-L1 loss's scale (in standard deviations).
SCALE = 2.0
#: The smallest standard deviation of a heading change between epochs (rad).
HEADING_FLOOR_RAD = 0.005


def _wrap(a: FloatArray) -> FloatArray:
    return np.asarray((a + np.pi) % (2 * np.pi) - np.pi)


def start_headings(
    at: FloatArray, xy: FloatArray, model: RelativeOdometry, window: float, span: float = 15.0
) -> FloatArray:
    """Starting headings: the odometry's heading plus a slowly varying offset.

    Per epoch, the rotation that best maps the odometry's displacements to its
    neighbours within ``window`` s onto the differences of ``xy`` (a Procrustes
    angle, ``atan2(sum Delta x d, sum Delta . d)``), less the odometry's own
    heading there; these offsets are averaged (circularly, weighted by ``sum
    |Delta| |d|``) over ``+-span`` s and added back to the odometry's heading,
    so that the start agrees with the odometry's turns.
    """
    n = at.size
    offset = np.zeros((n, 2))
    _, phi = model.pose(at)
    for k, t0 in enumerate(at):
        lo = int(np.searchsorted(at, t0 - window))
        hi = int(np.searchsorted(at, t0 + window, side="right"))
        delta, bound = model.displacement(float(t0), at[lo:hi])
        d = xy[lo:hi] - xy[k]
        ok = np.isfinite(bound)
        cross = np.sum(delta[ok, 0] * d[ok, 1] - delta[ok, 1] * d[ok, 0])
        dot = np.sum(delta[ok, 0] * d[ok, 0] + delta[ok, 1] * d[ok, 1])
        # (dot, cross) is the weighted sum of unit vectors at the angle; turn it by -phi_k
        c, s = np.cos(phi[k]), np.sin(phi[k])
        offset[k] = (c * dot + s * cross, c * cross - s * dot)
    total = np.cumsum(np.vstack([np.zeros((1, 2)), offset]), axis=0)
    first = np.searchsorted(at, at - span)
    last = np.searchsorted(at, at + span, side="right")
    mean = total[last] - total[first]
    return np.asarray(phi + np.arctan2(mean[:, 1], mean[:, 0]), dtype=np.float64)


@dataclass(frozen=True)
class _Problem:
    """The terms of the fit: ranges (epoch, displacement, beacon, value, sigma) and steps."""

    epoch: IntArray
    offsets: FloatArray
    beacons: FloatArray
    r: FloatArray
    sigma: FloatArray
    steps: FloatArray
    tau: FloatArray
    turn: FloatArray
    kappa: FloatArray

    def residuals(self, xy: FloatArray, theta: FloatArray) -> tuple[FloatArray, Any]:
        """The scaled residuals and their sparse Jacobian (positions, then headings)."""
        from scipy.sparse import coo_matrix

        n = theta.size
        c, s = np.cos(theta), np.sin(theta)
        k, o = self.epoch, self.offsets
        rot = np.column_stack([c[k] * o[:, 0] - s[k] * o[:, 1], s[k] * o[:, 0] + c[k] * o[:, 1]])
        g = xy[k] + rot - self.beacons
        dist = np.maximum(np.hypot(g[:, 0], g[:, 1]), 1e-12)
        unit = g / dist[:, None]
        res_r = (self.r - dist) / self.sigma
        # d(rot)/d(theta) = (-rot_y, rot_x)
        d_theta = -(unit[:, 0] * -rot[:, 1] + unit[:, 1] * rot[:, 0]) / self.sigma
        m = self.r.size
        rows = [np.repeat(np.arange(m), 3)]
        cols = [np.column_stack([2 * k, 2 * k + 1, 2 * n + k]).ravel()]
        vals = [
            np.column_stack([-unit[:, 0] / self.sigma, -unit[:, 1] / self.sigma, d_theta]).ravel()
        ]
        q = np.arange(n - 1)
        move = xy[1:] - xy[:-1]
        ck, sk, tau = c[:-1], s[:-1], self.tau
        ux = (ck * move[:, 0] + sk * move[:, 1] - self.steps[:, 0]) / tau
        uy = (-sk * move[:, 0] + ck * move[:, 1] - self.steps[:, 1]) / tau
        ut = _wrap(theta[1:] - theta[:-1] - self.turn) / self.kappa
        step_cols = np.column_stack([2 * q, 2 * q + 1, 2 * q + 2, 2 * q + 3, 2 * n + q])
        for row0, dx, dy, dt in (
            (m, ck, sk, (-sk * move[:, 0] + ck * move[:, 1])),
            (m + n - 1, -sk, ck, (-ck * move[:, 0] - sk * move[:, 1])),
        ):
            rows.append(np.repeat(row0 + q, 5))
            cols.append(step_cols.ravel())
            vals.append(np.column_stack([-dx, -dy, dx, dy, dt]).ravel() / np.repeat(tau, 5))
        rows.append(np.repeat(m + 2 * (n - 1) + q, 2))
        cols.append(np.column_stack([2 * n + q, 2 * n + q + 1]).ravel())
        vals.append(np.column_stack([-1 / self.kappa, 1 / self.kappa]).ravel())
        shape = (m + 3 * (n - 1), 3 * n)
        jac = coo_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=shape
        ).tocsr()
        return np.concatenate([res_r, ux, uy, ut]), jac


def _soft_l1(z: FloatArray, scale: float) -> tuple[float, FloatArray]:
    """``sum rho``, ``rho(z) = 2 f^2 (sqrt(1 + (z/f)^2) - 1)``, and the IRLS weights ``rho'/z``."""
    root = np.sqrt(1 + (z / scale) ** 2)
    return float(np.sum(2 * scale**2 * (root - 1))), np.asarray(1 / root)


def _fit(
    problem: _Problem, xy: FloatArray, theta: FloatArray, lo: FloatArray, hi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Levenberg-Marquardt on the iteratively reweighted normal equations, the positions clipped
    to their boxes after each step (a sparse direct solve per iteration)."""
    from scipy.sparse import diags
    from scipy.sparse.linalg import spsolve

    n = theta.size
    res, jac = problem.residuals(xy, theta)
    cost, weight = _soft_l1(res, SCALE)
    damping = 1e-3
    for _ in range(MAX_ITERATIONS):
        jw = diags(weight) @ jac
        normal = (jac.T @ jw).tocsc()
        gradient = jac.T @ (weight * res)
        d = normal.diagonal()
        step = spsolve((normal + diags(damping * np.maximum(d, 1e-12))).tocsc(), -gradient)
        new_xy = np.clip(xy + step[: 2 * n].reshape(n, 2), lo, hi)
        new_theta = theta + step[2 * n :]
        new_res, new_jac = problem.residuals(new_xy, new_theta)
        new_cost, new_weight = _soft_l1(new_res, SCALE)
        if new_cost < cost:
            done = cost - new_cost <= TOLERANCE * cost
            xy, theta, res, jac, cost, weight = (
                new_xy,
                new_theta,
                new_res,
                new_jac,
                new_cost,
                new_weight,
            )
            damping = max(damping / 10, 1e-9)
            if done:
                break
        else:
            damping *= 10
            if damping > 1e8:
                break
    return xy, theta


def smooth_poses(
    at: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    start: FloatArray,
    ranges: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    model: RelativeOdometry,
    error_bound: float,
    window: float = 3.0,
) -> tuple[FloatArray, FloatArray]:
    """The smoothed ``(n, 2)`` positions, each inside ``[lo_k, hi_k]``, and ``(n,)`` headings.

    ``ranges`` is ``(t, r, p, h)``: each range's time, value (scale folded in),
    beacon and slack (beacon radius and scale fold); ``start`` the starting
    positions; ``window`` the span of the starting headings' neighbours.
    Epochs without a box have infinite ``lo``/``hi``.
    """
    t_r, r, p, h = ranges
    n = at.size
    nearest = np.clip(np.searchsorted(at, t_r), 1, n - 1)
    nearest = np.where(
        np.abs(at[nearest - 1] - t_r) <= np.abs(at[nearest] - t_r), nearest - 1, nearest
    )
    offsets, bound = model.between(at[nearest], t_r)
    usable = np.isfinite(bound)
    steps, step_bound = model.between(at[:-1], at[1:])
    _, phi = model.pose(at)
    turn = np.diff(phi)
    linked = np.isfinite(step_bound)
    problem = _Problem(
        nearest[usable].astype(np.int64),
        offsets[usable],
        p[usable],
        r[usable],
        (error_bound + bound[usable] + h[usable]) / 2,
        np.where(linked[:, None], steps, 0.0),
        np.where(linked, step_bound / 2, 1e6),  # no odometry: no pull
        np.where(linked, turn, 0.0),
        np.where(
            linked,
            (model.turn_error * np.abs(turn) + model.drift * np.diff(at)) / 2 + HEADING_FLOOR_RAD,
            1e6,
        ),
    )
    xy0 = np.clip(start, lo, hi)
    xy, theta = _fit(problem, xy0, start_headings(at, xy0, model, window), lo, hi)
    return np.asarray(xy, dtype=np.float64), np.asarray(np.mod(theta, 2 * np.pi))
