"""Seeded synthetic data sets for "settings that travel" (issue 20), as the files a user has.

    python plugins/sosbox-range/tests/support/travel_sets.py OUT_DIR [--sets a,b] [--seed N]

writes ``OUT_DIR/NAME/{ranges,trajectory,beacons}.csv`` for every set:
``ranges.csv`` is ``t,beacon_id,range`` (no robot positions: map it with
``--trajectory``), ``trajectory.csv`` is ``t,x,y[,z]`` and ``beacons.csv``
the truth, for scoring only.

Model of every set.  The robot moves along the trajectory's points, linearly
between them (so the positions ``sosbox map --trajectory`` interpolates are
the true ones, bit for bit: both use :func:`numpy.interp` on the same
doubles).  Each range is to one beacon (round robin over the beacons in
reach), ``r = (d + n) / s`` with ``d = |x - p|``, the noise ``n`` and the
radio scale ``s``; NLOS ranges add a positive ``b`` to ``d + n``; gross
outliers replace ``r``.  What holds by construction is in
:attr:`TravelSet.assumptions`: ``scale`` (``s``), ``sigma`` (per beacon),
``band`` (per beacon: ``E``), ``outliers`` (per beacon, the indices, among that
beacon's ranges in file order, of those with ``|s r - d| > E``: NLOS, gross
and heavy-tail draws alike, computed from the written values) and ``units``.
So the truth ``(x, s)`` lies in the band ``|s r - d| <= E`` of every range
but the listed outliers.

Sets (:data:`SETS`): ``outdoor``, ``indoor``, ``clean2d``, ``clean3d``,
``outliers25``, ``many40`` (:data:`TARGET_SETS`) and ``centimetres`` (ranges in
cm, trajectory in m: a bad-input set for the units warning).
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "SETS",
    "TARGET_SETS",
    "SetFiles",
    "TravelSet",
    "band_residuals",
    "generate",
    "write_set",
]

#: Time of the first trajectory point [s] (not 0: real logs rarely start there).
T0 = 1000.0
#: Band as a multiple of sigma for the noisy sets (draws beyond it are listed outliers).
BAND_SIGMAS = 3.0


@dataclass(frozen=True)
class TravelSet:
    """One generated data set.

    Attributes
    ----------
    name
        The set's name (a key of :data:`SETS`).
    traj_t, traj
        ``(K,)`` strictly increasing times and ``(K, n)`` robot positions.
    t, beacon_ids, ranges
        ``(M,)`` range times (inside the trajectory's span), beacon ids and ranges.
    truth
        True beacon positions.
    assumptions
        What holds by construction (module docstring).
    """

    name: str
    traj_t: FloatArray
    traj: FloatArray
    t: FloatArray
    beacon_ids: tuple[str, ...]
    ranges: FloatArray
    truth: dict[str, tuple[float, ...]]
    assumptions: dict[str, object] = field(default_factory=dict)

    @property
    def dim(self) -> int:
        """Number of coordinates (2 or 3)."""
        return int(self.traj.shape[1])

    @property
    def positions(self) -> FloatArray:
        """``(M, n)`` robot positions at the range times (linear between trajectory points)."""
        return np.column_stack(
            [np.interp(self.t, self.traj_t, self.traj[:, a]) for a in range(self.dim)]
        )

    def per_beacon(self, beacon: str) -> tuple[FloatArray, FloatArray]:
        """The robot positions and ranges of ``beacon``, in file order."""
        mask = np.asarray(self.beacon_ids) == beacon
        return self.positions[mask], self.ranges[mask]


@dataclass(frozen=True)
class SetFiles:
    """The paths of a written set."""

    ranges: Path
    trajectory: Path
    beacons: Path


def band_residuals(
    positions: FloatArray, ranges: FloatArray, beacon: tuple[float, ...], scale: float
) -> FloatArray:
    """``s r - |x - p|`` per range: within ``+-E`` for every range that is not an outlier."""
    d = np.linalg.norm(positions - np.asarray(beacon, dtype=np.float64), axis=1)
    return np.asarray(scale * ranges - d, dtype=np.float64)


# --- paths --------------------------------------------------------------------------------------


def _polyline(waypoints: FloatArray, speed: float, rate: float) -> tuple[FloatArray, FloatArray]:
    """Trajectory samples every ``1 / rate`` s along ``waypoints`` at ``speed``, corners kept."""
    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = arc[-1] / speed
    times = np.union1d(np.arange(0.0, total, 1.0 / rate), arc / speed)
    s = times * speed
    pts = np.column_stack([np.interp(s, arc, waypoints[:, a]) for a in range(waypoints.shape[1])])
    return T0 + times, pts


def _lawnmower(lo: float, hi: float, rows: int) -> FloatArray:
    """A boustrophedon sweep of the square ``[lo, hi]^2`` with ``rows`` rows."""
    pts: list[list[float]] = []
    for k, y in enumerate(np.linspace(lo, hi, rows)):
        xs = (lo, hi) if k % 2 == 0 else (hi, lo)
        pts += [[xs[0], float(y)], [xs[1], float(y)]]
    return np.asarray(pts)


def _loops(centre: tuple[float, float], radii: tuple[float, ...], n: int, z: bool) -> FloatArray:
    """Concentric, slightly wobbly loops; with ``z``, a height that rises and falls (not planar)."""
    pts = []
    for k, rad in enumerate(radii):
        a = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 0.3 * k
        r = rad * (1 + 0.15 * np.sin(3 * a))
        ring = [centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)]
        if z:
            ring.append(1.5 + 1.2 * np.sin(2 * a + k) + 0.4 * k)
        pts.append(np.column_stack(ring))
    return np.concatenate(pts)


# --- ranges -------------------------------------------------------------------------------------


def _schedule(
    rng: np.random.Generator,
    traj_t: FloatArray,
    traj: FloatArray,
    beacons: dict[str, FloatArray],
    period: float,
    reach: float,
) -> tuple[FloatArray, list[str], FloatArray]:
    """Range times every ``period`` s (jittered), each to the next beacon in reach, and ``d``."""
    t = np.arange(traj_t[0] + period / 3, traj_t[-1] - period / 3, period)
    t = t + rng.uniform(-0.1, 0.1, t.size) * period
    pos = np.column_stack([np.interp(t, traj_t, traj[:, a]) for a in range(traj.shape[1])])
    ids = list(beacons)
    dist = np.column_stack([np.linalg.norm(pos - beacons[b], axis=1) for b in ids])
    chosen: list[str] = []
    keep: list[int] = []
    turn = 0
    for k in range(t.size):
        near = [j for j in range(len(ids)) if dist[k, j] <= reach]
        if near:
            chosen.append(ids[near[turn % len(near)]])
            keep.append(k)
            turn += 1
    idx = np.asarray(keep)
    d = np.array([dist[k, ids.index(b)] for k, b in zip(keep, chosen, strict=True)])
    return t[idx], chosen, d


@dataclass(frozen=True)
class _Noise:
    """How a set's ranges are corrupted."""

    scale: float
    sigma: dict[str, float]
    tails: str = "gauss"  # "gauss", "t3" (Student t, 3 degrees of freedom, std sigma) or "none"
    nlos_share: float = 0.0
    nlos: tuple[float, float] = (0.0, 0.0)  # the positive NLOS excess [m], uniform
    gross: dict[str, float] = field(default_factory=dict)  # beacon -> share of gross outliers
    unit: float = 1.0  # metres per range unit (0.01: centimetres)


def _corrupt(
    rng: np.random.Generator, ids: list[str], d: FloatArray, noise: _Noise
) -> tuple[FloatArray, dict[str, list[str]]]:
    """The ranges ``(d + n + b) / s`` (in range units) and the cause of each deliberate outlier."""
    sig = np.array([noise.sigma[b] for b in ids])
    if noise.tails == "t3":
        n = rng.standard_t(3, d.size) * sig / math.sqrt(3.0)
    elif noise.tails == "gauss":
        n = rng.normal(0.0, 1.0, d.size) * sig
    else:
        n = np.zeros(d.size)
    nlos = rng.random(d.size) < noise.nlos_share
    excess = np.where(nlos, rng.uniform(*noise.nlos, d.size), 0.0)
    r = np.maximum(d + n + excess, 0.0) / noise.scale
    share = np.array([noise.gross.get(b, 0.0) for b in ids])
    gross = rng.random(d.size) < share
    r = np.where(gross, rng.uniform(0.3, 2.5, d.size) * d + rng.uniform(2.0, 6.0, d.size), r)
    causes: dict[str, list[str]] = {"nlos": [], "gross": []}
    for k in np.flatnonzero(nlos & ~gross):
        causes["nlos"].append(str(k))
    for k in np.flatnonzero(gross):
        causes["gross"].append(str(k))
    return np.asarray(r / noise.unit, dtype=np.float64), causes


def _build(
    name: str,
    seed: int,
    traj_t: FloatArray,
    traj: FloatArray,
    beacons: dict[str, FloatArray],
    noise: _Noise,
    period: float,
    reach: float = math.inf,
) -> TravelSet:
    """Schedule, corrupt and describe one set (the outliers computed from the final values)."""
    rng = np.random.default_rng(seed)
    t, ids, d = _schedule(rng, traj_t, traj, beacons, period, reach)
    r, causes = _corrupt(rng, ids, d, noise)
    truth = {b: tuple(float(v) for v in x) for b, x in beacons.items()}
    ts = TravelSet(name, traj_t, traj, t, tuple(ids), r, truth)
    s_unit = noise.scale * noise.unit  # d = s_unit * r_in_file for a perfect range
    band = {b: BAND_SIGMAS * noise.sigma[b] for b in beacons}
    outliers: dict[str, tuple[int, ...]] = {}
    counts: dict[str, int] = {}
    for b in beacons:
        pos, rb = ts.per_beacon(b)
        if rb.size < 12:
            raise ValueError(f"{name}: beacon {b} has only {rb.size} ranges (seed {seed})")
        res = band_residuals(pos, rb, truth[b], s_unit)
        outliers[b] = tuple(int(k) for k in np.flatnonzero(np.abs(res) > band[b]))
        counts[b] = int(rb.size)
    assumptions: dict[str, object] = {
        "seed": seed,
        "scale": s_unit,
        "sigma": dict(noise.sigma),
        "band": band,
        "outliers": outliers,
        "n_ranges": counts,
        "deliberate": {k: len(v) for k, v in causes.items()},
        "noise": noise.tails,
        "units": {"trajectory": "m", "ranges": "m" if noise.unit == 1.0 else "cm"},
    }
    return TravelSet(name, traj_t, traj, t, tuple(ids), r, truth, assumptions)


# --- the sets -----------------------------------------------------------------------------------


def outdoor(seed: int = 20) -> TravelSet:
    """A 50 x 50 m lawn-mower sweep, 5 radios, sigma 0.3-0.7 m, t3 tails, 4 % NLOS, s = 1.04."""
    rng = np.random.default_rng(seed)
    traj_t, traj = _polyline(_lawnmower(0.0, 50.0, 6), speed=1.2, rate=5.0)
    spots = [(-8.0, 12.0), (22.0, 58.0), (31.0, 24.0), (57.0, 7.0), (44.0, 41.0)]
    beacons = {str(11 + k): np.array(p) + rng.uniform(-2, 2, 2) for k, p in enumerate(spots)}
    sigma = dict(zip(beacons, (0.3, 0.4, 0.5, 0.6, 0.7), strict=True))
    noise = _Noise(1.04, sigma, "t3", nlos_share=0.04, nlos=(1.5, 9.0))
    return _build("outdoor", seed, traj_t, traj, beacons, noise, period=0.5)


def _room(name: str, seed: int, unit: float) -> TravelSet:
    rng = np.random.default_rng(seed)
    way = _loops((1.2, 1.2), (0.75, 0.45, 0.9), 24, z=False)
    traj_t, traj = _polyline(np.vstack([way, way[:1]]), speed=0.3, rate=10.0)
    corners = [(0.0, 0.0), (2.4, 0.0), (2.4, 2.4), (0.0, 2.4)]
    beacons = {f"a{k}": np.array(c) + rng.uniform(-0.02, 0.02, 2) for k, c in enumerate(corners)}
    sigma = dict(zip(beacons, (0.05, 0.08, 0.12, 0.15), strict=True))
    noise = _Noise(0.985, sigma, "gauss", nlos_share=0.03, nlos=(0.4, 1.2), unit=unit)
    return _build(name, seed, traj_t, traj, beacons, noise, period=0.1)


def indoor(seed: int = 21) -> TravelSet:
    """A 2.4 m x 2.4 m UWB room: 4 corner anchors, loops inside, sigma 0.05-0.15 m, s = 0.985."""
    return _room("indoor", seed, 1.0)


def centimetres(seed: int = 21) -> TravelSet:
    """The indoor room with its ranges written in centimetres (the trajectory in metres)."""
    return _room("centimetres", seed, 0.01)


def clean2d(seed: int = 22) -> TravelSet:
    """Noise-free 2D: 4 beacons around 30 x 30 m loops, s = 1."""
    traj_t, traj = _polyline(_loops((15.0, 15.0), (6.0, 11.0), 20, z=False), 1.0, 5.0)
    spots = [(3.2, 4.1), (27.5, 2.2), (25.3, 28.8), (1.7, 22.6)]
    beacons = {f"c{k}": np.array(p) for k, p in enumerate(spots)}
    noise = _Noise(1.0, dict.fromkeys(beacons, 0.0), "none")
    return _build("clean2d", seed, traj_t, traj, beacons, noise, period=0.5)


def clean3d(seed: int = 23) -> TravelSet:
    """Noise-free 3D: 5 beacons at heights 0.4-4.6 m, loops over 20 x 20 m whose height varies."""
    traj_t, traj = _polyline(_loops((10.0, 10.0), (4.0, 8.0), 24, z=True), 1.0, 5.0)
    spots = [
        (1.1, 2.3, 0.4),
        (18.6, 1.7, 2.2),
        (17.9, 18.8, 4.6),
        (2.4, 17.2, 3.1),
        (9.6, 9.2, 1.3),
    ]
    beacons = {f"d{k}": np.array(p) for k, p in enumerate(spots)}
    noise = _Noise(1.0, dict.fromkeys(beacons, 0.0), "none")
    return _build("clean3d", seed, traj_t, traj, beacons, noise, period=0.5)


def outliers25(seed: int = 24) -> TravelSet:
    """40 x 40 m lawn-mower, 5 beacons, sigma 0.3 m, s = 1.02, 25 % gross outliers on two."""
    rng = np.random.default_rng(seed)
    traj_t, traj = _polyline(_lawnmower(0.0, 40.0, 5), speed=1.0, rate=5.0)
    spots = [(-5.0, 8.0), (20.0, 46.0), (18.0, 17.0), (45.0, 4.0), (36.0, 33.0)]
    beacons = {f"g{k}": np.array(p) + rng.uniform(-2, 2, 2) for k, p in enumerate(spots)}
    noise = _Noise(
        1.02, dict.fromkeys(beacons, 0.3), "gauss", gross={"g1": 0.25, "g3": 0.25}, nlos=(0, 0)
    )
    return _build("outliers25", seed, traj_t, traj, beacons, noise, period=0.5)


def many40(seed: int = 25) -> TravelSet:
    """40 beacons over 200 x 200 m, a sweep 25 m between rows, ranges within 45 m, ~40 a beacon."""
    rng = np.random.default_rng(seed)
    traj_t, traj = _polyline(_lawnmower(0.0, 200.0, 9), speed=2.5, rate=2.0)
    grid = np.array([(x, y) for x in np.linspace(12, 188, 8) for y in np.linspace(15, 185, 5)])
    pts = grid + rng.uniform(-8, 8, grid.shape)
    beacons = {f"m{k:02d}": p for k, p in enumerate(pts)}
    sigma = {b: float(v) for b, v in zip(beacons, rng.uniform(0.2, 0.4, len(pts)), strict=True)}
    noise = _Noise(1.02, sigma, "gauss", nlos_share=0.03, nlos=(1.5, 8.0))
    return _build("many40", seed, traj_t, traj, beacons, noise, period=0.5, reach=45.0)


#: Every generator by name (each takes an optional seed).
SETS: dict[str, Callable[..., TravelSet]] = {
    "outdoor": outdoor,
    "indoor": indoor,
    "clean2d": clean2d,
    "clean3d": clean3d,
    "outliers25": outliers25,
    "many40": many40,
    "centimetres": centimetres,
}
#: The sets issue 20's targets name (``centimetres`` is bad input, not a target).
TARGET_SETS = ("outdoor", "indoor", "clean2d", "clean3d", "outliers25", "many40")


def generate(name: str, seed: int | None = None) -> TravelSet:
    """The set ``name`` (its default seed unless ``seed``); KeyError lists the names."""
    if name not in SETS:
        raise KeyError(f"no travel set {name!r}; sets: {', '.join(SETS)}")
    return SETS[name]() if seed is None else SETS[name](seed)


def write_set(ts: TravelSet, directory: Path) -> SetFiles:
    """Write ``ranges.csv``, ``trajectory.csv`` and ``beacons.csv`` of ``ts`` into ``directory``.

    Numbers are written with :func:`repr` (they read back as the same doubles).
    """
    directory.mkdir(parents=True, exist_ok=True)
    axes = ["x", "y", "z"][: ts.dim]
    files = SetFiles(
        directory / "ranges.csv", directory / "trajectory.csv", directory / "beacons.csv"
    )
    with files.ranges.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "beacon_id", "range"])
        for t, b, r in zip(ts.t.tolist(), ts.beacon_ids, ts.ranges.tolist(), strict=True):
            w.writerow([repr(t), b, repr(r)])
    with files.trajectory.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", *axes])
        for t, p in zip(ts.traj_t.tolist(), ts.traj.tolist(), strict=True):
            w.writerow([repr(t), *map(repr, p)])
    with files.beacons.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["beacon_id", *axes])
        for b, x in ts.truth.items():
            w.writerow([b, *map(repr, x)])
    return files


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--sets", default=",".join(SETS))
    parser.add_argument("--seed", type=int, default=None)
    args = parser.parse_args()
    for name in args.sets.split(","):
        ts = generate(name, args.seed)
        write_set(ts, args.out / name)
        a = ts.assumptions
        n_out = sum(len(v) for v in a["outliers"].values())  # type: ignore[attr-defined]
        print(f"{name}: {len(ts.truth)} beacons, {ts.ranges.size} ranges, {n_out} outliers")


if __name__ == "__main__":
    main()
