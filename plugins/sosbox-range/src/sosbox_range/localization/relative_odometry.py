"""Odometry as a displacement in the robot's own frame, with an error bound: the heading model.

The odometry's steps (distance ``d_i`` and heading change ``a_i`` of step
``i``, :class:`~sosbox_range.io.odometry.Odometry`) are integrated in the
odometry's own frame, each step moving ``d_i`` along the current heading and
then turning by ``a_i`` (GTSAM's ``Plaza1_DR`` convention, libRSF's too)::

    phi_i = phi_{i-1} + a_i,    q_i = q_{i-1} + d_i (cos phi_{i-1}, sin phi_{i-1}),

linear in time inside a step.  Between an epoch ``t0`` and a range time
``t`` the odometry's displacement in the robot's frame at ``t0`` is
``Delta(t0, t) = R(-phi(t0)) (q(t) - q(t0))``.  With the robot's unknown
heading ``theta`` at ``t0`` (the angle from the world frame to the odometry's
frame there), the model is

    x(t) = x(t0) + R(theta) Delta(t0, t) + e,
    |e| <= a L + b + L (k T + w |t - t0|),

``L`` the distance and ``T`` the absolute heading change (the sum of
``|a_i|``) the odometry saw between the two times.  ``a`` bounds the
distance's relative error (per metre), ``k`` the heading change's (a gyro
scale error: per radian turned), ``w`` a heading-rate drift (rad/s) and
``b`` a floor (time stamps, the interpolation inside a step).  The heading
errors enter times ``L``: a heading off by ``delta`` moves a displacement of
length ``l`` by at most ``l delta``, and the heading of every step between
the two times is off by at most ``k T + w |t - t0|``.

The odometry enters as a displacement whose direction is an unknown of the
epoch (``theta``), never as a known world-frame displacement.  Where this
bound is not smaller than the heading-free one (``(1 + A) L + B`` of
:class:`~sosbox_range.localization.motion.OdometryBound`), the range keeps the
heading-free disc (``Delta = 0``): both hold under their assumptions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import ConfigError
from sosbox_range.io.odometry import Odometry
from sosbox_range.localization.motion import OdometryBound

__all__ = [
    "HEADING_DRIFT",
    "HEADING_FLOOR",
    "HEADING_PER_METRE",
    "HEADING_TURN_ERROR",
    "RelativeOdometry",
]

FloatArray = NDArray[np.float64]

#: The default error model of the displacement (``a``, ``b``, ``k``, ``w`` above).
HEADING_PER_METRE = 0.1
HEADING_FLOOR = 0.2
HEADING_TURN_ERROR = 0.1
HEADING_DRIFT = 0.01


def _non_negative(value: float, what: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0:
        raise ConfigError(f"{what} must be a finite number >= 0, got {value!r}")
    return v


@dataclass(frozen=True)
class RelativeOdometry:
    """The odometry's displacements in the robot's frame and their error bound.

    Attributes
    ----------
    motion
        The heading-free bound of the same odometry (its ``odometry``, and the
        radius a range keeps where the heading model is not tighter).
    per_metre, floor, turn_error, drift
        ``a``, ``b``, ``k`` (per radian turned) and ``w`` (rad/s) of the
        module docstring's bound.
    """

    motion: OdometryBound
    per_metre: float = HEADING_PER_METRE
    floor: float = HEADING_FLOOR
    turn_error: float = HEADING_TURN_ERROR
    drift: float = HEADING_DRIFT
    _q: FloatArray = field(init=False, repr=False, compare=False)
    _phi: FloatArray = field(init=False, repr=False, compare=False)
    _turned: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, what in (
            ("per_metre", "heading model per-metre error"),
            ("floor", "heading model error floor"),
            ("turn_error", "heading model turn error"),
            ("drift", "heading model drift"),
        ):
            object.__setattr__(self, name, _non_negative(getattr(self, name), what))
        odo = self.odometry
        if odo.heading_change is None:
            raise ConfigError(f"{odo.source}: the odometry has no heading changes (delta_heading)")
        turn = np.asarray(odo.heading_change, dtype=np.float64).copy()
        step = np.asarray(odo.distance, dtype=np.float64).copy()
        turn[0], step[0] = 0.0, 0.0  # row 0 is the step before the log's span
        phi = np.cumsum(turn)
        heading_before = np.concatenate(([0.0], phi[:-1]))
        moves = step[:, None] * np.column_stack([np.cos(heading_before), np.sin(heading_before)])
        object.__setattr__(self, "_q", np.cumsum(moves, axis=0))
        object.__setattr__(self, "_phi", phi)
        object.__setattr__(self, "_turned", np.cumsum(np.abs(turn)))

    @property
    def odometry(self) -> Odometry:
        """The odometry log."""
        return self.motion.odometry

    def pose(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The odometry's ``(k, 2)`` positions and ``(k,)`` headings in its own frame at ``times``.

        Linear in time inside a step; clamped to the span outside it.
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        odo_t = self.odometry.t
        q = np.column_stack([np.interp(t, odo_t, self._q[:, a]) for a in (0, 1)])
        return q, np.asarray(np.interp(t, odo_t, self._phi), dtype=np.float64)

    def displacement(self, t0: float, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``Delta(t0, t)`` for each ``t`` of ``times`` (``(k, 2)``) and the bound on ``|e|``.

        Where the bound is not below the heading-free radius ``m(t0, t)``, the
        row is ``Delta = 0`` with the bound ``m`` (the heading-free disc);
        outside the odometry's span both are unknown: ``Delta = 0`` and an
        infinite bound.
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        return self.between(np.full_like(t, t0), t)

    def between(self, t0: FloatArray, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`displacement` for pairs of times: ``Delta(t0[i], t[i])`` and its bound."""
        t0 = np.asarray(t0, dtype=np.float64).reshape(-1)
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        q, _ = self.pose(t)
        q0, phi0 = self.pose(t0)
        c, s = np.cos(phi0), np.sin(phi0)
        moved = q - q0
        delta = np.column_stack(
            [c * moved[:, 0] + s * moved[:, 1], -s * moved[:, 0] + c * moved[:, 1]]
        )
        odo = self.odometry
        travelled = odo.travelled_between(t0, t)
        turned = np.abs(np.interp(t, odo.t, self._turned) - np.interp(t0, odo.t, self._turned))
        heading_error = self.turn_error * turned + self.drift * np.abs(t - t0)
        bound = self.per_metre * travelled + self.floor + travelled * heading_error
        # a few ulps of rounding in the integration and the sums, rounded up generously
        bound = np.nextafter(bound * (1 + 1e-12) + 1e-12 * (np.abs(self._q).max() + 1.0), np.inf)
        # the heading-free radius of OdometryBound.radius, for pairs
        motion = self.motion
        free = (1.0 + motion.per_metre) * travelled + motion.floor
        lo, hi = odo.span
        free = np.where((np.minimum(t0, t) < lo) | (np.maximum(t0, t) > hi), np.inf, free)
        heading_free = ~(bound < free)
        delta[heading_free] = 0.0
        bound = np.where(heading_free, free, bound)
        outside = ~np.isfinite(free) | ~np.isfinite(bound)
        delta[outside] = 0.0
        return delta, np.where(outside, np.inf, bound)

    def describe(self) -> str:
        """The bound in words (the JSON's ``settings.motion`` with ``--heading``)."""
        return (
            f"x(t) = x(t0) + R(theta) odometry displacement + e, |e| <= {self.per_metre:g} L "
            f"+ {self.floor:g} m + L ({self.turn_error:g} x |turn| + {self.drift:g} rad/s x "
            f"|t - t0|) (heading theta unknown per epoch; else {self.motion.describe()})"
        )
