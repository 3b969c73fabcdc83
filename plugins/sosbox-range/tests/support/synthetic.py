"""Synthetic range-only data with known beacons (noise-free unless told otherwise)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def circle(n: int = 40, radius: float = 10.0, dim: int = 2) -> FloatArray:
    """Robot positions on a circle (3D: going up and down between -8 and 8 m three times)."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    pts = [radius * np.cos(t), radius * np.sin(t)]
    if dim == 3:
        pts.append(8.0 * np.sin(3 * t))
    return np.column_stack(pts)


def lawnmower(n: int = 48, width: float = 16.0, dim: int = 2) -> FloatArray:
    """A zigzag sweep over a square (3D: rows at heights -6 and 6 m)."""
    rows = 4
    per = n // rows
    pts = []
    for k in range(rows):
        xs = np.linspace(-width / 2, width / 2, per)
        if k % 2:
            xs = xs[::-1]
        y = -width / 2 + k * width / (rows - 1)
        for x in xs:
            pts.append([x, y] if dim == 2 else [x, y, -6.0 + 12.0 * (k % 2)])
    return np.asarray(pts)


def line(n: int = 30, length: float = 20.0) -> FloatArray:
    """A straight line along the x axis (2D): beacons have a mirror image."""
    return np.column_stack([np.linspace(-length / 2, length / 2, n), np.zeros(n)])


def ranges(positions: FloatArray, beacon: FloatArray) -> FloatArray:
    """Exact distances from every robot position to ``beacon``."""
    return np.asarray(np.linalg.norm(positions - np.asarray(beacon), axis=1), dtype=np.float64)


def write_measurements(
    path: Path, positions: FloatArray, beacons: dict[str, FloatArray], r: dict[str, FloatArray]
) -> Path:
    """A measurement CSV in the format of docs/range-mapping.md (with a t column)."""
    dim = positions.shape[1]
    cols = ["t", "beacon_id", "robot_x", "robot_y", *(["robot_z"] if dim == 3 else []), "range"]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        t = 0
        for k in range(positions.shape[0]):
            for b in beacons:
                w.writerow([t, b, *map(repr, positions[k].tolist()), repr(float(r[b][k]))])
                t += 1
    return path


def write_truth(path: Path, beacons: dict[str, FloatArray]) -> Path:
    """A beacon truth CSV."""
    dim = len(next(iter(beacons.values())))
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["beacon_id", "x", "y", *(["z"] if dim == 3 else [])])
        for b, x in beacons.items():
            w.writerow([b, *map(repr, np.asarray(x, dtype=float).tolist())])
    return path
