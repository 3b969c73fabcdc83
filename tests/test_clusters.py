"""Connected components of pavings against a brute-force union-find."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from sosbox.engine.clusters import connected_components


def _brute_force(lo: NDArray[np.float64], hi: NDArray[np.float64], tol: float) -> list[int]:
    parent = list(range(len(lo)))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for a in range(len(lo)):
        touching = np.all((lo <= hi[a] + tol) & (lo[a] <= hi + tol), axis=1)
        for b in np.flatnonzero(touching):
            ra, rb = find(a), find(int(b))
            if ra != rb:
                parent[rb] = ra
    return [find(i) for i in range(len(lo))]


def _same_partition(labels: NDArray[np.int64], reference: list[int]) -> bool:
    mapping: dict[int, int] = {}
    consistent = all(
        mapping.setdefault(r, int(lab)) == lab for r, lab in zip(reference, labels, strict=True)
    )
    return consistent and len(set(labels.tolist())) == len(set(reference))


@pytest.mark.parametrize("seed", range(40))
def test_components_match_brute_force_on_mixed_sizes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 5))
    count = int(rng.integers(1, 150))
    widths = (2.0 ** -rng.integers(0, 6, count) * rng.choice([1.0, 1.0, 0.5], count))[:, None]
    widths = widths * (rng.uniform(0.2, 3.0, (count, n)) if seed % 3 == 0 else np.ones((1, n)))
    offset = 1e6 if seed % 5 == 0 else 0.0
    lo = np.floor(rng.uniform(0.0, 4.0, (count, n)) / widths) * widths + offset
    hi = lo + widths
    tol = 4e-9
    labels = connected_components(lo, hi, tol)
    assert _same_partition(labels, _brute_force(lo, hi, tol))
    # Labels are numbered in order of each component's first box.
    firsts = [int(np.flatnonzero(labels == k)[0]) for k in range(int(labels.max()) + 1)]
    assert firsts == sorted(firsts)


def test_boxes_of_many_sizes_in_3d() -> None:
    """Boxes of every size in 3D (as an offset-split paving has) are all paired correctly."""
    rng = np.random.default_rng(7)
    count = 3_000
    sizes = 2.0 ** -rng.integers(0, 7, count)
    lo = np.floor(rng.uniform(0.0, 4.0, (count, 3)) / sizes[:, None]) * sizes[:, None]
    hi = lo + sizes[:, None] * rng.choice([0.25, 0.5, 1.0], (count, 3))
    labels = connected_components(lo, hi, 1e-9)
    assert _same_partition(labels, _brute_force(lo, hi, 1e-9))
