"""The geometry and the vote counting of the occupancy-grid baseline (OccGrid)."""

from __future__ import annotations

from itertools import combinations
from math import comb

import numpy as np
from numpy.typing import NDArray

__all__ = ["circle_intersections", "most_voted", "sample_tuples", "sphere_intersections"]

FloatArray = NDArray[np.float64]


def circle_intersections(
    p1: FloatArray, r1: FloatArray, p2: FloatArray, r2: FloatArray, min_baseline: float = 1e-9
) -> FloatArray:
    """Intersection points of pairs of circles, vectorised.

    For centres ``p1, p2`` (``(M, 2)``) at distance ``D = |p2 - p1|``, radii
    ``r1, r2`` (``(M,)``), the unit baseline ``u = (p2 - p1)/D`` and its normal
    ``v = (-u_y, u_x)``, the intersections are

    .. math::  p_1 + a u \\pm h v, \\quad a = (r_1^2 - r_2^2 + D^2)/(2D),
               \\quad h = \\sqrt{r_1^2 - a^2} .

    Pairs whose circles do not meet (``r_1^2 < a^2``, i.e. ``D > r_1 + r_2``
    or ``D < |r_1 - r_2|``, which noise causes) or whose centres are closer
    than ``min_baseline`` give no point.

    Returns
    -------
    ``(K, 2)`` array, both intersection points of every valid pair (``K`` even).
    """
    delta = p2 - p1
    dist = np.linalg.norm(delta, axis=1)
    ok = dist > max(min_baseline, 1e-12)
    delta, dist, p1, r1, r2 = delta[ok], dist[ok], p1[ok], r1[ok], r2[ok]
    a = (r1**2 - r2**2 + dist**2) / (2.0 * dist)
    h2 = r1**2 - a**2
    meet = h2 >= 0.0
    u = delta[meet] / dist[meet, None]
    v = np.column_stack([-u[:, 1], u[:, 0]])
    h = np.sqrt(h2[meet])[:, None]
    base = p1[meet] + a[meet, None] * u
    return np.concatenate([base + h * v, base - h * v])


def sphere_intersections(
    p1: FloatArray,
    r1: FloatArray,
    p2: FloatArray,
    r2: FloatArray,
    p3: FloatArray,
    r3: FloatArray,
    min_baseline: float = 1e-9,
) -> FloatArray:
    """Intersection points of triples of spheres, vectorised (3D trilateration).

    In the local frame with origin ``p1``, ``e_x = (p2 - p1)/D``, ``D = |p2 - p1|``,
    ``i = e_x^T (p3 - p1)``, ``e_y = (p3 - p1 - i e_x)/|.|``, ``j = e_y^T (p3 - p1)``
    and ``e_z = e_x \\times e_y``, the two points are ``p1 + X e_x + Y e_y \\pm Z e_z``
    with

    .. math::  X = \\frac{r_1^2 - r_2^2 + D^2}{2D}, \\quad
               Y = \\frac{r_1^2 - r_3^2 + i^2 + j^2}{2j} - \\frac{i}{j} X, \\quad
               Z = \\sqrt{r_1^2 - X^2 - Y^2} .

    Triples with ``Z^2 < 0`` (no common point) or nearly collinear centres
    (``D`` or ``j`` below ``min_baseline``) give no point.

    Returns
    -------
    ``(K, 3)`` array, both points of every valid triple (``K`` even).
    """
    d21, d31 = p2 - p1, p3 - p1
    dist = np.linalg.norm(d21, axis=1)
    ok_d = dist > max(min_baseline, 1e-12)
    ex = np.zeros_like(d21)
    ex[ok_d] = d21[ok_d] / dist[ok_d, None]
    i = np.einsum("ij,ij->i", ex, d31)
    perp = d31 - i[:, None] * ex
    j = np.linalg.norm(perp, axis=1)
    ok = ok_d & (j > max(min_baseline, 1e-12))
    ex, i, j, dist, perp = ex[ok], i[ok], j[ok], dist[ok], perp[ok]
    r1, r2, r3, base = r1[ok], r2[ok], r3[ok], p1[ok]
    ey = perp / j[:, None]
    ez = np.cross(ex, ey)
    X = (r1**2 - r2**2 + dist**2) / (2.0 * dist)
    Y = (r1**2 - r3**2 + i**2 + j**2) / (2.0 * j) - (i / j) * X
    Z2 = r1**2 - X**2 - Y**2
    meet = Z2 >= 0.0
    Z = np.sqrt(Z2[meet])[:, None]
    c = base[meet] + X[meet, None] * ex[meet] + Y[meet, None] * ey[meet]
    return np.concatenate([c + Z * ez[meet], c - Z * ez[meet]])


def sample_tuples(n: int, k: int, max_tuples: int, seed: int) -> NDArray[np.intp]:
    """Index tuples of ``k`` distinct measurements out of ``n``, ``(M, k)``.

    All ``C(n, k)`` tuples when there are at most ``max_tuples`` of them (in
    lexicographic order); otherwise ``max_tuples`` draws of ``k`` indices with
    ``numpy.random.default_rng(seed)``, rows with a repeated index dropped
    (rows may repeat; for ``n`` in the thousands that is rare and harmless).
    """
    if comb(n, k) <= max_tuples:
        return np.array(list(combinations(range(n), k)), dtype=np.intp).reshape(-1, k)
    rng = np.random.default_rng(seed)
    draw = rng.integers(0, n, size=(max_tuples, k))
    s = np.sort(draw, axis=1)
    return draw[np.all(np.diff(s, axis=1) > 0, axis=1)]


def most_voted(cells: NDArray[np.int64]) -> tuple[NDArray[np.int64], int]:
    """The cell (row) occurring most often and its count; ties: the lexicographically smallest.

    Counted on one int64 key per row (row-major over the cells' bounding
    range, which keeps the lexicographic order) when the range fits, else
    with ``numpy.unique(axis=0)`` (ten times slower).
    """
    low = cells.min(axis=0)
    span = cells.max(axis=0) - low + 1
    if float(np.prod(span.astype(np.float64))) < 2.0**62:
        keys = np.ravel_multi_index(tuple((cells - low).T), tuple(int(v) for v in span))
        uniq, counts = np.unique(keys, return_counts=True)
        best = int(np.argmax(counts))
        shifted = np.unravel_index(int(uniq[best]), tuple(int(v) for v in span))
        return low + np.asarray(shifted, dtype=np.int64), int(counts[best])
    rows, counts = np.unique(cells, axis=0, return_counts=True)
    best = int(np.argmax(counts))
    return rows[best], int(counts[best])
