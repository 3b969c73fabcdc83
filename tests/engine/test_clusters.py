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


def _random_paving(
    rng: np.random.Generator, count: int, n: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Boxes of mixed dyadic sizes (some degenerate to points) on a grid of their own size."""
    widths = (2.0 ** -rng.integers(0, 12, count))[:, None] * rng.uniform(0.3, 2.0, (count, n))
    lo = np.floor(rng.uniform(0.0, 2.0, (count, n)) / widths) * widths
    hi = lo + widths * (rng.uniform(size=(count, 1)) > 0.05)
    return lo, hi


@pytest.mark.parametrize("seed", range(60))
def test_components_match_brute_force_for_any_tolerance(seed: int) -> None:
    """Tolerances from 0 to far above the box widths (tiny leaves in a huge initial box)."""
    rng = np.random.default_rng(1000 + seed)
    n = int(rng.integers(1, 4))
    lo, hi = _random_paving(rng, int(rng.integers(1, 400)), n)
    tol = float(rng.choice([0.0, 1e-12, 1e-9, 1e-4, 3e-3, 0.02, 0.3]))
    labels = connected_components(lo, hi, tol)
    assert _same_partition(labels, _brute_force(lo, hi, tol))


@pytest.mark.parametrize("small_link", [3, 4096])
@pytest.mark.parametrize("seed", range(10))
def test_chunked_links_match_brute_force(
    seed: int, small_link: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Box pairs checked over many tiny chunks, and large groups by the dual-tree search."""
    monkeypatch.setattr("sosbox.engine.clusters._PAIR_CHUNK", 7)
    monkeypatch.setattr("sosbox.engine.clusters._SMALL_LINK", small_link)
    rng = np.random.default_rng(2000 + seed)
    lo, hi = _random_paving(rng, 300, 2)
    tol = float(rng.choice([1e-3, 0.01, 0.05]))
    assert _same_partition(connected_components(lo, hi, tol), _brute_force(lo, hi, tol))


def test_tolerance_at_the_rounding_limit_still_matches() -> None:
    """A tolerance of a few ulps far from the origin: groups and links stay exact."""
    rng = np.random.default_rng(3)
    ulp = float(np.spacing(1e7))
    lo = 1e7 + np.round(rng.uniform(0, 40, (300, 2))) * ulp
    hi = lo + ulp * rng.integers(0, 2, (300, 1))
    tol = 2.5 * ulp
    assert _same_partition(connected_components(lo, hi, tol), _brute_force(lo, hi, tol))


def test_dense_tiny_leaves_in_a_huge_box_are_two_components() -> None:
    """200 000 leaves of width 1e-10 with tol 2e-4 (a 2e5-wide initial box): fast and small."""
    import tracemalloc

    side = 320
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), axis=-1).reshape(-1, 2)
    block = grid * 1e-10
    lo = np.concatenate([block, block + 1.0, block + 2e-4 + 1e-9]) + 12345.678
    hi = lo + 1e-10
    tracemalloc.start()
    labels = connected_components(lo, hi, 2e-4)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # The first block and the one 2e-4 + 1e-9 - side * 1e-10 (< 2e-4) further on touch.
    expected = np.repeat([0, 1, 0], side * side)
    np.testing.assert_array_equal(labels, expected)
    assert peak < 200 * 2**20  # the former pair list needed ~1e10 pairs here


def test_leaves_just_beyond_tolerance_stay_apart() -> None:
    """Two dense blobs of points whose closest gap exceeds ``tol`` by a hair are two components."""
    rng = np.random.default_rng(5)
    tol = 1e-3
    a = rng.uniform(0.0, 0.01, (2000, 2))
    b = rng.uniform(0.0, 0.01, (2000, 2))
    b[:, 0] += a[:, 0].max() + tol * 1.001 - b[:, 0].min()
    lo = np.concatenate([a, b])
    labels = connected_components(lo, lo.copy(), tol)
    assert _same_partition(labels, _brute_force(lo, lo.copy(), tol))
    assert set(labels[:2000]) != set(labels[2000:])


def _scipy_components(size: int, a: NDArray[np.int64], b: NDArray[np.int64]) -> NDArray[np.int64]:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components as graph_components

    graph = coo_matrix((np.ones(a.size, dtype=np.int8), (a, b)), shape=(size, size))
    return np.asarray(graph_components(graph, directed=False)[1], dtype=np.int64)


def _same_partition(x: NDArray[np.int64], y: NDArray[np.int64]) -> bool:
    """Whether two labellings of the same nodes group them alike."""
    pairs = np.unique(np.column_stack([x, y]), axis=0)
    return len(pairs) == len(np.unique(x)) == len(np.unique(y))


@pytest.mark.parametrize("seed", range(6))
def test_the_union_find_gives_scipys_components(seed: int) -> None:
    """Random graphs, a path through every node in random order, a star, no edges."""
    from sosbox.engine.clusters import _roots

    rng = np.random.default_rng(seed)
    size = int(rng.integers(2, 3000))
    edges = int(rng.integers(0, 2 * size))
    path = rng.permutation(size)
    graphs = [
        (rng.integers(0, size, edges), rng.integers(0, size, edges)),
        (path[:-1], path[1:]),
        (np.zeros(size, dtype=np.int64), np.arange(size)),
        (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)),
    ]
    for a, b in graphs:
        roots = _roots(size, a.astype(np.int64), b.astype(np.int64))
        assert _same_partition(roots, _scipy_components(size, a, b))
        # Each node's label is the smallest node of its component.
        assert np.all(roots <= np.arange(size)) and np.all(roots[roots] == roots)
        assert np.all(roots[a] == roots[b])
