"""Synthetic robot paths, odometry and range logs for the ``sosbox locate`` tests.

A path is piecewise linear between its samples, travelled at a constant speed
inside each step, so its true length between two times is known exactly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox_range.io.odometry import Odometry

__all__ = ["BEACONS", "odometry_of", "path_at", "range_log", "walk"]

FloatArray = NDArray[np.float64]

#: Four surveyed beacons around the walks' area (a 40 m square).
BEACONS = {
    "A": (-21.3, -18.7),
    "B": (23.9, -20.2),
    "C": (19.4, 22.6),
    "D": (-18.1, 24.8),
}


def walk(
    rng: np.random.Generator, n: int, dt: float, speed: float, start: tuple[float, float] = (0, 0)
) -> tuple[FloatArray, FloatArray]:
    """``n`` samples ``dt`` s apart of a random walk never faster than ``speed``.

    Step lengths are ``speed dt`` times a factor in ``[0.6, 1]`` (a third of
    them exactly 1: the bound's edge) and the heading turns by at most 0.3 rad
    a step, so long stretches are nearly straight.
    """
    factor = rng.uniform(0.6, 1.0, n - 1)
    factor[rng.random(n - 1) < 1 / 3] = 1.0
    heading = np.cumsum(rng.uniform(-0.3, 0.3, n - 1)) + rng.uniform(0, 2 * np.pi)
    steps = (speed * dt * factor)[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    positions = np.vstack([np.asarray(start, dtype=np.float64), steps]).cumsum(axis=0)
    return np.arange(n) * dt, positions


def path_at(times: FloatArray, positions: FloatArray, tau: FloatArray) -> FloatArray:
    """The path's positions at the times ``tau`` (linear between samples)."""
    return np.column_stack([np.interp(tau, times, positions[:, a]) for a in range(2)])


def odometry_of(times: FloatArray, positions: FloatArray, factor: float = 1.0) -> Odometry:
    """Odometry whose step distances are the path's step lengths times ``factor``."""
    lengths = np.linalg.norm(np.diff(positions, axis=0), axis=1) * factor
    return Odometry(np.asarray(times, dtype=np.float64), np.r_[0.0, lengths], None, "synthetic")


def range_log(
    rng: np.random.Generator,
    times: FloatArray,
    positions: FloatArray,
    step: float,
    beacons: dict[str, tuple[float, float]] | None = None,
) -> tuple[FloatArray, list[str], FloatArray]:
    """Exact ranges every ``step`` s over the path's span, each to a random beacon."""
    chosen = BEACONS if beacons is None else beacons
    t = np.arange(times[0], times[-1] + step / 2, step)
    ids = [str(b) for b in rng.choice(sorted(chosen), t.size)]
    where = path_at(times, positions, t)
    points = np.array([chosen[b] for b in ids], dtype=np.float64)
    return t, ids, np.linalg.norm(where - points, axis=1)
