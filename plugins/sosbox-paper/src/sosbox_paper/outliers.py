"""Gross range errors injected into a scenario, reproducibly (the paper's outlier sweeps)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sosbox_paper.scenarios import Scenario

__all__ = ["inject_outliers"]


def inject_outliers(
    scn: Scenario,
    fraction: float,
    *,
    beacons: str | Sequence[str] | None = None,
    seed: int = 10,
    low: float = 5.0,
    high: float = 30.0,
) -> Scenario:
    """Replace a fraction of the ranges of some beacons by gross errors.

    For each chosen beacon with ``n`` ranges, ``m = floor(fraction * n)`` of
    them (the same rounding as the search's outlier budget, so tolerating
    ``fraction`` tolerates every injected outlier) become ``r + s * E`` with
    ``E ~ U(low, high)`` metres and a random sign ``s``; a negative result
    takes the positive sign instead (a range stays a distance).  The ranges
    hit are the first ``m`` of a fixed random permutation and the errors are
    drawn once per range, so the outliers at a smaller fraction are a subset
    of those at a larger one (a monotone sweep).
    Beacon ``j`` (in ``scn.ids`` order) draws from
    ``numpy.random.default_rng([seed, j])``, independent of the other beacons.

    Parameters
    ----------
    scn
        The scenario to corrupt (not modified).
    fraction
        Fraction of each chosen beacon's ranges to replace, in ``[0, 1]``.
    beacons
        One id, several, or None for every beacon.
    seed, low, high
        Seed and error magnitude range ``0 <= low <= high`` (metres).

    Returns
    -------
    Scenario
        A copy whose ``outlier`` mask marks the replaced ranges (with those
        already marked in ``scn``), ``noise`` suffixed ``+outliers<percent>``.
    """
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction must be in [0, 1], got {fraction!r}")
    if not 0.0 <= low <= high:
        raise ValueError(f"need 0 <= low <= high, got low={low!r}, high={high!r}")
    chosen = (
        scn.ids if beacons is None else [beacons] if isinstance(beacons, str) else list(beacons)
    )
    ranges = scn.range.copy()
    mask = scn.outlier.copy()
    for b in chosen:
        if b not in scn.truth:
            raise KeyError(b)
        rows = np.flatnonzero(scn.beacon_id == b)
        rng = np.random.default_rng([seed, scn.ids.index(b)])
        order = rng.permutation(rows.shape[0])
        magnitude = rng.uniform(low, high, rows.shape[0])
        sign = np.where(rng.random(rows.shape[0]) < 0.5, -1.0, 1.0)
        hit = rows[order[: math.floor(fraction * rows.shape[0] + 1e-9)]]
        e = (sign * magnitude)[order[: hit.shape[0]]]
        new = ranges[hit] + e
        new = np.where(new < 0.0, ranges[hit] + np.abs(e), new)
        ranges[hit] = new
        mask[hit] = True
    noise = f"{scn.noise}+outliers{round(100 * fraction)}"
    return scn.with_ranges(ranges, noise, mask)
