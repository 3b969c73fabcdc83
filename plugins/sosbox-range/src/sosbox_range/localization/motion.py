"""How far the robot can move between two times: the motion bounds of ``sosbox locate``.

A motion bound is a function ``m(t0, t)`` with ``|x(t) - x(t0)| <= m(t0, t)``
for the robot's true path ``x``.  A range ``r`` taken at time ``t`` then bounds
the position at the epoch ``t0``: with ``|s r - |x(t) - p|| <= E``, the
triangle inequality gives

    s r - (E + m) <= |x(t0) - p| <= s r + (E + m),

a range to ``p`` with the band ``E + m(t0, t)``.  Two bounds are built in:

* :class:`SpeedBound`: ``m = v |t - t0|`` for a robot never faster than ``v``;
* :class:`OdometryBound`: ``m = (1 + a) L(t0, t) + b``, ``L`` the distance the
  odometry says was travelled between the two times.  No heading is used: a
  path of length ``L`` ends within ``L`` of its start whatever it turned, so
  a heading error (drift, a wrong gyro scale) cannot break it; ``a`` bounds
  the distance's relative error (wheel slip, a scale error of the wheel
  radius) and ``b`` an absolute one (time stamps, the step convention).

A new motion model is a class with ``radius(t0, times)`` and ``describe()``
(:class:`MotionBound`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import ConfigError

if TYPE_CHECKING:
    from sosbox_range.io.odometry import Odometry

__all__ = ["ODOMETRY_FLOOR", "ODOMETRY_PER_METRE", "MotionBound", "OdometryBound", "SpeedBound"]

#: The odometry's default error model: the distance may be short by ``A L + B``.  On M3500
#: the heading-free bound ``|x(t1) - x(t0)| <= L`` fails by up to 8.8 % per metre over 1 s
#: and ``(1 + 0.09) L + 0.2`` m covers every window measured
#: (``benchmarks/odometry_bound_facts.py``).
ODOMETRY_PER_METRE = 0.1
ODOMETRY_FLOOR = 0.2

FloatArray = NDArray[np.float64]


class MotionBound(Protocol):
    """``radius(t0, times)[k] >= |x(times[k]) - x(t0)|`` for the true path ``x``."""

    def radius(self, t0: float, times: FloatArray) -> FloatArray: ...

    def describe(self) -> str: ...


def _positive(value: float, what: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0:
        raise ConfigError(f"{what} must be a finite number >= 0, got {value!r}")
    return v


@dataclass(frozen=True)
class SpeedBound:
    """A robot never faster than ``speed`` (m/s): ``m = speed |t - t0|``."""

    speed: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed", _positive(self.speed, "--speed"))

    def radius(self, t0: float, times: FloatArray) -> FloatArray:
        return np.asarray(self.speed * np.abs(np.asarray(times, dtype=np.float64) - t0))

    def describe(self) -> str:
        return f"speed <= {self.speed:g} m/s"


@dataclass(frozen=True)
class OdometryBound:
    """The distance travelled by odometry, with error: ``m = (1 + per_metre) L + floor``.

    Outside the odometry's time span no distance is known: :meth:`radius` is
    then infinite (the range is useless, not wrong).
    """

    odometry: Odometry
    per_metre: float = ODOMETRY_PER_METRE
    floor: float = ODOMETRY_FLOOR

    def __post_init__(self) -> None:
        object.__setattr__(self, "per_metre", _positive(self.per_metre, "odometry per-metre error"))
        object.__setattr__(self, "floor", _positive(self.floor, "odometry error floor"))

    def radius(self, t0: float, times: FloatArray) -> FloatArray:
        t = np.asarray(times, dtype=np.float64)
        start = np.full_like(t, t0)
        travelled = self.odometry.travelled_between(np.minimum(start, t), np.maximum(start, t))
        lo, hi = self.odometry.span
        outside = (np.minimum(start, t) < lo) | (np.maximum(start, t) > hi)
        m = (1.0 + self.per_metre) * travelled + self.floor
        return np.where(outside, np.inf, m)

    def describe(self) -> str:
        return (
            f"displacement <= (1 + {self.per_metre:g}) x odometry distance + {self.floor:g} m "
            "(heading not used)"
        )
