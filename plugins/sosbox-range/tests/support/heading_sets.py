"""Synthetic poses and odometry with errors at the edge of the heading model's bound.

The odometry is drawn first (distances ``d_i``, heading changes ``a_i`` per
step of ``dt`` s), then the true path from it, each step moving along the
current heading and then turning (the odometry's convention):

* true distance ``d_i (1 + f a s_i)``, ``s_i = +-1``: off by ``f a d_i``;
* true turn ``a_i (1 + f k) + f w dt``: the heading between two step ends is
  off by ``f (k sum |a_i| + w |t - t0|)`` at most;

so with ``f < 1`` the true displacement between two step ends is within
``f (a L + L (k T + w |t - t0|))`` of the odometry's, rotated by the true
heading: inside the bound of
:class:`~sosbox_range.localization.relative_odometry.RelativeOdometry` with
any floor ``b > 0`` (``f = 0.99``: at its edge).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox_range.io.odometry import Odometry

__all__ = ["Poses", "edge_poses", "ranges_at"]

FloatArray = NDArray[np.float64]

BEACONS = {"A": (-21.3, -18.7), "B": (23.9, -20.2), "C": (19.4, 22.6), "D": (-18.1, 24.8)}


@dataclass(frozen=True)
class Poses:
    """The true poses at the odometry's times and the odometry itself."""

    t: FloatArray
    xy: FloatArray
    heading: FloatArray
    odometry: Odometry


def edge_poses(
    rng: np.random.Generator,
    n: int,
    dt: float,
    errors: tuple[float, float, float],
    fraction: float = 0.99,
    speed: float = 1.0,
    turn: float = 0.15,
) -> Poses:
    """``n`` poses ``dt`` s apart; ``errors = (a, k, w)`` of the odometry, used at ``fraction``."""
    a, k, w = errors
    d = speed * dt * rng.uniform(0.5, 1.0, n)
    turns = rng.uniform(-turn, turn, n)
    d[0], turns[0] = 0.0, 0.0
    sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    true_d = d * (1 + fraction * a * sign)
    true_turn = turns * (1 + fraction * k) + fraction * w * dt
    true_turn[0] = 0.0
    heading = np.cumsum(true_turn) + rng.uniform(0, 2 * np.pi)
    before = np.r_[heading[0], heading[:-1]]
    steps = true_d[:, None] * np.column_stack([np.cos(before), np.sin(before)])
    xy = np.cumsum(steps, axis=0)
    t = np.arange(n) * dt
    return Poses(t, xy, heading, Odometry(t, d, turns, "synthetic"))


def ranges_at(
    rng: np.random.Generator, poses: Poses, every: int, error: float
) -> tuple[FloatArray, list[str], FloatArray]:
    """A range every ``every`` odometry steps to a random beacon, off by ``+-error`` exactly."""
    index = np.arange(0, poses.t.size, every)
    ids = [str(b) for b in rng.choice(sorted(BEACONS), index.size)]
    points = np.array([BEACONS[b] for b in ids], dtype=np.float64)
    exact = np.linalg.norm(poses.xy[index] - points, axis=1)
    sign = np.where(rng.random(index.size) < 0.5, -1.0, 1.0)
    return poses.t[index], ids, exact + sign * error
