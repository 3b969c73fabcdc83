"""Small synthetic range sets with a known band: noise, scale, outliers and units chosen.

Every range follows ``s r = d + noise`` (``d`` the true distance, ``s`` the true
scale), so the residual ``s r - d`` at the truth is the noise: its spread is
known exactly.  Seeds make every set deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox_range.io.measurements import BeaconData

FloatArray = NDArray[np.float64]

#: The anchors of the indoor room (a 2.4 m x 2.4 m room, anchors in its corners).
ROOM = 2.4
ROOM_ANCHORS: dict[str, tuple[float, ...]] = {
    "A": (0.05, 0.05),
    "B": (2.35, 0.05),
    "C": (2.35, 2.35),
    "D": (0.05, 2.35),
}


@dataclass(frozen=True)
class BandSet:
    """Beacons measured with a known noise ``sigma`` and scale ``scale``.

    ``outlier`` marks, per beacon, the ranges replaced by gross or NLOS outliers.
    ``unit`` is what a range unit is in metres (0.01: ranges in centimetres).
    """

    name: str
    beacons: tuple[BeaconData, ...]
    truth: dict[str, tuple[float, ...]]
    sigma: float
    scale: float
    outlier: dict[str, NDArray[np.bool_]]
    unit: float = 1.0

    @property
    def positions(self) -> FloatArray:
        """Every robot position of the set."""
        return np.concatenate([b.positions for b in self.beacons])


def _beacon(
    name: str,
    positions: FloatArray,
    beacon: tuple[float, ...],
    rng: np.random.Generator,
    sigma: float,
    scale: float,
    outliers: float = 0.0,
    nlos: bool = False,
) -> tuple[BeaconData, NDArray[np.bool_]]:
    d = np.linalg.norm(positions - np.asarray(beacon), axis=1)
    noisy = d + rng.normal(0.0, sigma, d.shape) if sigma > 0 else d.copy()
    bad = rng.random(d.shape) < outliers
    if nlos:
        noisy[bad] += rng.uniform(0.4, 1.2, int(bad.sum()))
    else:
        noisy[bad] = rng.uniform(0.0, 2.0 * float(d.max()), int(bad.sum()))
    r = np.maximum(noisy, 0.0) / scale
    return BeaconData(name, positions, r), bad


def _set(
    name: str,
    positions: FloatArray,
    beacons: dict[str, tuple[float, ...]],
    seed: int,
    sigma: float,
    scale: float = 1.0,
    outliers: float | dict[str, float] = 0.0,
    nlos: bool = False,
) -> BandSet:
    rng = np.random.default_rng(seed + 1000)
    data, bad = [], {}
    for b, x in beacons.items():
        frac = outliers.get(b, 0.0) if isinstance(outliers, dict) else outliers
        beacon, bad[b] = _beacon(b, positions, x, rng, sigma, scale, frac, nlos)
        data.append(beacon)
    return BandSet(name, tuple(data), dict(beacons), sigma, scale, bad)


def field(n: int = 120, dim: int = 2, seed: int = 0) -> FloatArray:
    """Robot positions of a random walk-like sweep over a 20 m field (3D: heights -4 to 4 m)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    pts = [8.0 * np.cos(t) + rng.normal(0, 0.5, n), 6.0 * np.sin(2 * t) + rng.normal(0, 0.5, n)]
    if dim == 3:
        pts.append(4.0 * np.sin(3 * t))
    return np.column_stack(pts)


def noisy(
    sigma: float = 0.2,
    scale: float = 1.0,
    dim: int = 2,
    n: int = 120,
    seed: int = 1,
    outliers: float | dict[str, float] = 0.0,
) -> BandSet:
    """Two beacons over :func:`field` with Gaussian noise ``sigma`` and scale ``scale``."""
    beacons = {"1": (3.0, 2.0, 1.0)[:dim], "2": (-12.0, 5.0, -2.0)[:dim]}
    return _set(f"noisy{dim}d", field(n, dim, seed), beacons, seed, sigma, scale, outliers)


def noise_free(dim: int = 2, n: int = 60, seed: int = 2) -> BandSet:
    """Exact ranges (as float64 computes them) of two beacons, 2D or 3D."""
    beacons = {"1": (3.0, 2.0, 1.0)[:dim], "2": (-12.0, 5.0, -2.0)[:dim]}
    return _set(f"noise-free{dim}d", field(n, dim, seed), beacons, seed, 0.0)


def room(
    n: int = 150, sigma: float = 0.1, scale: float = 1.02, nlos: float = 0.08, seed: int = 3
) -> BandSet:
    """An indoor UWB room: 4 anchors in a 2.4 m room, the robot wandering inside it.

    Ranges with noise ``sigma``, read with scale ``scale`` (``s r = d``) and a
    fraction ``nlos`` of non-line-of-sight ranges 0.4-1.2 m too long.
    """
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, 0.08, (n, 2))
    walk = 1.2 + np.cumsum(steps, axis=0)
    # Fold the walk back into the room (0.3 m from the walls).
    span = ROOM - 0.6
    walk = 0.3 + span - np.abs(np.mod(walk - 0.3, 2 * span) - span)
    return _set("room", walk, ROOM_ANCHORS, seed, sigma, scale, nlos, nlos=True)


def centimetres(base: BandSet | None = None) -> BandSet:
    """``base`` (default :func:`room`) with its ranges in centimetres, positions in metres."""
    b = base or room()
    beacons = tuple(BeaconData(x.id, x.positions, x.ranges * 100.0) for x in b.beacons)
    return BandSet(f"{b.name}-cm", beacons, b.truth, b.sigma, b.scale / 100.0, b.outlier, unit=0.01)


def quantised(base: BandSet, step: float) -> BandSet:
    """``base`` with every range rounded to a multiple of ``step`` (a sensor's resolution)."""
    beacons = tuple(
        BeaconData(x.id, x.positions, np.round(x.ranges / step) * step) for x in base.beacons
    )
    return BandSet(
        f"{base.name}-q{step:g}", beacons, base.truth, base.sigma, base.scale, base.outlier
    )
