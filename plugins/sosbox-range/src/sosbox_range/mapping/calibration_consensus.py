"""The 1-D sweeps of ``sosbox calibrate``: the fewest violated bands, and the beacons that agree.

**Fewest violated bands.**  With the beacon at its surveyed position, range
``k`` satisfies the two constraints of the calibration family exactly when

    s in I_k = [(d_lo - e) / r, (d_hi + e) / r]       (r > 0)

(``r = 0``: for every ``s`` if ``d_lo <= e``, else for none).  The fewest bands
any ``s`` of ``[S_lo, S_hi]`` violates is ``N`` minus the largest number of
the ``I_k`` (clipped to ``[S_lo, S_hi]``) sharing a point: a sweep over their
ends, computed in rationals, so the count is exact for the family searched.

**Consensus.**  Each surveyed beacon certifies a scale interval; a beacon
with more outliers than tolerated gives a wrong interval or none.  The
largest set of beacons whose intervals share a point (a sweep over the
intervals' ends) is kept, the others dropped, and the calibration is the
intersection of the kept intervals.  A tie between two largest sets, or
fewer than ``min_beacons`` kept, is an error: no majority to trust.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Protocol

import numpy as np

from sosbox.plugin_api import DataError

__all__ = ["Consensus", "Dropped", "auto_budget", "consensus", "fewest_violated"]


def fewest_violated(parameters: np.ndarray, interval: tuple[float, float]) -> tuple[int, float]:
    """The fewest bands any ``s`` of ``interval`` violates, and an ``s`` violating that few.

    Parameters
    ----------
    parameters
        ``(N, 4)`` rows ``(r, e, d_lo, d_hi)`` of the calibration family.
    interval
        ``(S_lo, S_hi)``, the searched scale interval.

    Returns
    -------
    (c, s)
        ``c`` exact (rational arithmetic); ``s`` a double at which it is
        reached, up to the rounding of ``s`` itself.
    """
    s_lo, s_hi = Fraction(interval[0]), Fraction(interval[1])
    always, events = 0, []
    for r, e, d_lo, d_hi in np.asarray(parameters, dtype=np.float64).tolist():
        fe = Fraction(e)
        if r == 0:
            always += Fraction(d_lo) <= fe
            continue
        fr = Fraction(r)
        a = max((Fraction(d_lo) - fe) / fr, s_lo)
        b = min((Fraction(d_hi) + fe) / fr, s_hi)
        if a <= b:
            events.append((a, 0))  # opens before a close at the same point: closed intervals
            events.append((b, 1))
    events.sort()
    depth, best, where = 0, 0, s_lo
    for value, closing in events:
        if closing:
            depth -= 1
            continue
        depth += 1
        if depth > best:
            best, where = depth, value
    n = parameters.shape[0]
    return n - always - best, float(where)


def auto_budget(fewest: int, k: float, n: int) -> int:
    """The tolerated outliers of ``--outliers auto:K``: ``c + ceil(K sqrt(c + 1))``, below ``n``."""
    return min(fewest + math.ceil(k * math.sqrt(fewest + 1)), n - 1)


class BeaconScale(Protocol):
    """What the consensus reads of a beacon's certified scale interval (None: no scale fits)."""

    @property
    def id(self) -> str: ...
    @property
    def lo(self) -> float | None: ...
    @property
    def hi(self) -> float | None: ...
    @property
    def n_measurements(self) -> int: ...
    @property
    def outliers_tolerated(self) -> int: ...


@dataclass(frozen=True)
class Dropped:
    """A surveyed beacon left out of the calibration, and why."""

    id: str
    lo: float | None
    hi: float | None
    why: str

    def to_dict(self) -> dict[str, float | str | None]:
        """The entry of ``dropped`` in the calibration file."""
        return {"lo": self.lo, "hi": self.hi, "why": self.why}


@dataclass(frozen=True)
class Consensus:
    """The beacons kept, the intersection ``[lo, hi]`` of their intervals, and those dropped."""

    lo: float
    hi: float
    kept: tuple[str, ...]
    bounded_by: tuple[str, str]
    dropped: tuple[Dropped, ...]


def _interval(b: BeaconScale) -> str:
    return f"[{b.lo:.6g}, {b.hi:.6g}]"


def _largest_groups(fitted: Sequence[BeaconScale]) -> tuple[int, list[frozenset[str]]]:
    """The largest number of intervals sharing a point, and every distinct such set of beacons."""
    events = sorted(
        [(b.lo, 0, b.id) for b in fitted] + [(b.hi, 1, b.id) for b in fitted],
        key=lambda ev: (ev[0], ev[1], ev[2]),
    )
    active: set[str] = set()
    best, groups = 0, []
    for _, closing, beacon in events:
        if closing:
            active.discard(beacon)
            continue
        active.add(beacon)
        group = frozenset(active)
        if len(group) > best:
            best, groups = len(group), [group]
        elif len(group) == best and group not in groups:
            groups.append(group)
    return best, groups


def consensus(
    scales: Sequence[BeaconScale], min_beacons: int, scale_interval: tuple[float, float]
) -> Consensus:
    """Keep the largest set of beacons whose intervals share a point; drop the others.

    Raises
    ------
    DataError
        (one line, starting "inconsistent calibration") No beacon has a
        scale, two largest sets tie, or fewer than ``min_beacons`` agree.
    """
    s_lo, s_hi = scale_interval
    fitted = [b for b in scales if b.lo is not None and b.hi is not None]
    unfit = [b for b in scales if b.lo is None or b.hi is None]
    if not fitted:
        b = unfit[0]
        raise DataError(
            f"inconsistent calibration: no scale in [{s_lo:g}, {s_hi:g}] fits beacon {b.id!r} "
            f"(at most {b.outliers_tolerated} of {b.n_measurements} outliers)"
            + (f" nor any of the other {len(unfit) - 1}" if len(unfit) > 1 else "")
            + ": raise the error bound or the outlier fraction"
        )
    size, groups = _largest_groups(fitted)
    by_id = {b.id: b for b in fitted}
    if len(groups) > 1:
        shown = "; ".join(
            " ".join(f"{i!r} {_interval(by_id[i])}" for i in sorted(g)) for g in groups
        )
        raise DataError(
            f"inconsistent calibration: no majority: {len(groups)} groups of {size} beacon(s) "
            f"disagree ({shown}): raise the error bound or the outlier fraction, or survey "
            "more beacons"
        )
    kept = [b for b in scales if b.id in groups[0]]
    low = max(kept, key=lambda b: b.lo or 0.0)
    high = min(kept, key=lambda b: b.hi or 0.0)
    assert low.lo is not None and high.hi is not None
    lo, hi = low.lo, high.hi
    dropped = [
        Dropped(b.id, None, None, f"no scale in [{s_lo:g}, {s_hi:g}] fits it") for b in unfit
    ]
    dropped += [
        Dropped(
            b.id,
            b.lo,
            b.hi,
            f"its interval {_interval(b)} misses the consensus [{lo:.6g}, {hi:.6g}] "
            f"of {len(kept)} beacons",
        )
        for b in fitted
        if b.id not in groups[0]
    ]
    if size < min_beacons:
        why = "".join(f"; {d.id!r}: {d.why}" for d in dropped)
        raise DataError(
            f"inconsistent calibration: only {size} of {len(scales)} beacons agree, fewer than "
            f"the minimum {min_beacons}{why}: raise the error bound or the outlier fraction"
        )
    ids = tuple(b.id for b in kept)
    return Consensus(lo, hi, ids, (low.id, high.id), tuple(dropped))
