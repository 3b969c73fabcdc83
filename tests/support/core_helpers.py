"""Plain-numpy reference answers shared by the core tests (no sosbox code here)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def distance_bounds(p: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Distances from points ``p`` to the nearest and farthest points of boxes ``[lo, hi]``."""
    gap = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    far = np.maximum(np.abs(p - lo), np.abs(p - hi))
    return np.linalg.norm(gap, axis=-1), np.linalg.norm(far, axis=-1)


def ranges(truth: FloatArray, robots: FloatArray) -> FloatArray:
    """Noise-free ranges from each robot position to ``truth``."""
    return np.asarray(np.linalg.norm(robots - truth, axis=-1), dtype=np.float64)


def range_parameters(robots: FloatArray, r: FloatArray) -> FloatArray:
    """``(N, n + 1)`` parameters ``(p_1, ..., p_n, r)`` of the range family."""
    return np.column_stack([robots, r]).astype(np.float64)


@dataclass(frozen=True)
class RangePairs:
    """Random (box, range measurement) pairs with their exact geometric answer."""

    dim: int
    lo: FloatArray
    hi: FloatArray
    theta: FloatArray  # (K, n + 1): robot position and range
    inconsistent: BoolArray  # r < d_min or r > d_max
    tie: FloatArray  # min(|r - d_min|, |r - d_max|) / box diagonal

    def __len__(self) -> int:
        return int(self.lo.shape[0])


def random_range_pairs(
    rng: np.random.Generator, dim: int, count: int, min_tie: float = 1e-4
) -> RangePairs:
    """``count`` pairs at least ``min_tie`` box diagonals away from a tie.

    Boxes have centres in [-20, 20]^n and half-widths between 0.01 and 5 (any
    aspect ratio); robots lie inside the box or up to 30 half-widths away; a
    third of the ranges is near d_min, a third near d_max (1e-4 to 0.1
    diagonals off, either side) and a third uniform in [0, 1.3 d_max].
    """
    chunks: list[tuple[FloatArray, ...]] = []
    have = 0
    while have < count:
        K = 2 * count
        c = rng.uniform(-20.0, 20.0, (K, dim))
        h = np.exp(rng.uniform(np.log(0.01), np.log(5.0), (K, dim)))
        lo, hi = c - h, c + h
        direction = rng.normal(size=(K, dim))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        p = c + direction * (rng.uniform(0.0, 1.0, K) ** 2 * 30.0 * h.max(axis=1))[:, None]
        d_min, d_max = distance_bounds(p, lo, hi)
        diag = np.linalg.norm(hi - lo, axis=1)
        which = rng.integers(0, 3, K)
        offset = rng.choice([-1.0, 1.0], K) * diag * 10.0 ** rng.uniform(-4.0, -1.0, K)
        r = np.where(
            which == 0,
            d_min + offset,
            np.where(which == 1, d_max + offset, rng.uniform(0.0, 1.3, K) * d_max),
        )
        tie = np.minimum(np.abs(r - d_min), np.abs(r - d_max)) / diag
        keep = (r > 0.0) & (tie >= min_tie)
        chunks.append((lo[keep], hi[keep], p[keep], r[keep], d_min[keep], d_max[keep], tie[keep]))
        have += int(keep.sum())
    columns = (np.concatenate(parts)[:count] for parts in zip(*chunks, strict=True))
    lo, hi, p, r, d_min, d_max, tie = columns
    return RangePairs(
        dim=dim,
        lo=lo,
        hi=hi,
        theta=range_parameters(p, r),
        inconsistent=(r < d_min) | (r > d_max),
        tie=tie,
    )


def assert_children_cover(
    lo: FloatArray, hi: FloatArray, child_lo: FloatArray, child_hi: FloatArray
) -> None:
    """Children ``(M, C, n)`` cover each parent ``(M, n)`` exactly, without overlap.

    Checked independently of how the split was made: every child is non-empty
    and inside its parent; the outer faces are the parent's, bit for bit; every
    inner lower face is some sibling's upper face, bit for bit (so there are no
    rounding gaps); interiors are pairwise disjoint; and the volumes sum to the
    parent's.  Together these make the union equal to the parent.
    """
    M, C, n = child_lo.shape
    assert lo.shape == (M, n) and child_hi.shape == (M, C, n)
    assert np.all(child_lo < child_hi), "empty child"
    assert np.all(child_lo >= lo[:, None, :]) and np.all(child_hi <= hi[:, None, :])
    for m in range(M):
        clo, chi = child_lo[m], child_hi[m]
        for j in range(n):
            assert clo[:, j].min() == lo[m, j] and chi[:, j].max() == hi[m, j]
            inner = clo[:, j][clo[:, j] != lo[m, j]]
            assert np.all(np.isin(inner, chi[:, j])), "a gap between siblings"
        overlap = np.prod(
            np.clip(
                np.minimum(chi[:, None, :], chi[None, :, :])
                - np.maximum(clo[:, None, :], clo[None, :, :]),
                0.0,
                None,
            ),
            axis=-1,
        )
        np.fill_diagonal(overlap, 0.0)
        parent_volume = float(np.prod(hi[m] - lo[m]))
        assert overlap.max() <= 1e-12 * parent_volume, "siblings overlap"
        volumes = np.prod(chi - clo, axis=-1)
        assert np.isclose(volumes.sum(), parent_volume, rtol=1e-12, atol=0.0)


def random_boxes(rng: np.random.Generator, M: int, n: int) -> tuple[FloatArray, FloatArray]:
    """Boxes with awkward corners (non-dyadic, mixed scales, any aspect ratio)."""
    lo = rng.uniform(-100.0, 100.0, (M, n)) * 10.0 ** rng.uniform(-3, 1, (M, 1))
    width = 10.0 ** rng.uniform(-4, 2, (M, n))
    return lo, lo + width
