"""sosbox against codac's q-relaxed paving on the four Plaza1 beacons (E = 4 m, 10 % outliers).

    pip install "codac>=2.1"        # or: pip install -e ".[bench]"
    python benchmarks/bench_vs_codac.py [--pairs 6] [--fine-pairs 3] [--samples 4000]

Without codac the script prints how to install it and exits 0.  The default
run takes about 13 minutes on the 2-core machine (codac's paving at eps 0.01
takes 40-60 s a beacon).

Both methods pave the same set: the positions ``x`` at which at most ``q =
floor(0.1 N)`` of the beacon's ``N`` ranges violate ``r_k - E <= |x - p_k| <=
r_k + E`` (``E = 4``), inside the same initial box (sosbox's default box of
the beacon, ``BeaconResult.initial_box``).

* codac (2.x): one separator per range, ``SepInverse(f_k, [max(r_k - E, 0),
  r_k + E]^2)`` with ``f_k(x) = |x - p_k|^2`` (the band squared in interval
  arithmetic, so rounded outward; ``with_centered_form=False``, the fastest of
  the forms tried, same paving), combined by codac's own q-relaxed
  intersection ``SepQInter(q, seps)`` (``q``: the number of separators allowed
  to fail) and paved by ``pave(x0, sep, eps)``.  Its outer set is the inner
  plus the boundary boxes (``PavingInOut.inner`` + ``PavingInOut.bound``).
  The time is building the separators plus ``pave``.
* sosbox: ``search_beacon(BeaconData, MapOptions.create(model=BoundedError(4),
  outlier_fraction=0.1, min_size=...))``, wall time of the call (default box,
  parameters, search, clusters; ``result.elapsed``, the search alone, is
  printed beside it).  Its outer set is the union of the leaves that are not
  dead ends (resolved, inside, unfinished); ``result.box`` is the hull of the
  best cluster.

Resolutions: codac ``eps = 0.1`` (boxes at most 0.1 m wide) against sosbox
``min_size = 0.01`` (m^2), and ``eps = 0.01`` against ``min_size = 1e-4``.
Runs alternate codac, sosbox, codac, sosbox, ... (one pair per beacon per
round); each time is the median of ``--pairs`` pairs at eps 0.1 and
``--fine-pairs`` at eps 0.01 (minimum in brackets), with the 1-minute load
average (``os.getloadavg()``) over the pairs beside it.

Containment, per beacon and resolution: whether each union holds the surveyed
truth (with the number of ranges the truth violates: above ``q`` the truth is
not in the set either method paves, so missing it is no error); the share of
the other method's box centres (a seeded sample of ``--samples``) inside each
union; and a soundness check: every sampled centre (of either method) that
violates at most ``q`` ranges by a direct numpy count (a range counts as
violated unless ``|x - p| - r`` is at least 1e-6 m inside the band) must lie
in both unions.

Targets: sosbox >= 100x faster than codac on each beacon at eps 0.1 and >=
20x at eps 0.01; sosbox's outer area at most 5 % above codac's.  Exit status
1 if a soundness check fails (a provably consistent point outside a union, or
the truth outside a union while it violates at most ``q`` ranges), else 0.
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from sosbox.plugin_api import LEAF_KINDS
from sosbox_range import BeaconData, MapOptions, load_measurements, load_truth, search_beacon
from sosbox_range.io.measurements import plaza1
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.models.range_models import BoundedError

E = 4.0
FRACTION = 0.1
ORDER = ("0", "1", "5", "6")
#: (codac eps, sosbox min_size) pairs compared.
RESOLUTIONS = ((0.1, 0.01), (0.01, 1e-4))
SPEED_TARGET = {0.1: 100.0, 0.01: 20.0}
AREA_TARGET_PCT = 5.0
#: A range counts as satisfied by a sample point only this far inside its band.
MARGIN = 1e-6

failures: list[str] = []
verdicts: list[tuple[str, bool, str]] = []


def load1() -> float:
    return os.getloadavg()[0]


def loads() -> str:
    return "/".join(f"{v:.2f}" for v in os.getloadavg())


@dataclass
class Paving:
    """Outer set of one method as boxes ``(M, 2)``, plus what the other checks need."""

    lo: np.ndarray
    hi: np.ndarray
    area: float
    n_boxes: int


def codac_paving(cd: Any, beacon: BeaconData, box: Any, q: int, eps: float) -> tuple[Any, float]:
    """codac's q-relaxed paving of ``beacon``: ``pave(x0, SepQInter(q, seps), eps)``."""
    t0 = time.perf_counter()
    x = cd.VectorVar(2)
    seps = []
    for p, r in zip(beacon.positions, beacon.ranges, strict=True):
        band = (cd.Interval(float(r)) + cd.Interval(-E, E)) & cd.Interval(0.0, cd.oo)
        f = cd.AnalyticFunction([x], cd.sqr(x[0] - float(p[0])) + cd.sqr(x[1] - float(p[1])))
        seps.append(cd.SepInverse(f, cd.sqr(band), False))
    sep = cd.SepQInter(q, seps)
    x0 = cd.IntervalVector([[box[0][0], box[1][0]], [box[0][1], box[1][1]]])
    paving = cd.pave(x0, sep, eps)
    return paving, time.perf_counter() - t0


def codac_boxes(cd: Any, paving: Any) -> tuple[Paving, Paving]:
    """(inner + boundary, inner) boxes of a codac paving as arrays."""

    def arrays(boxes: list[Any]) -> Paving:
        lo = np.array([[b[i].lb() for i in range(2)] for b in boxes]).reshape(-1, 2)
        hi = np.array([[b[i].ub() for i in range(2)] for b in boxes]).reshape(-1, 2)
        return Paving(lo, hi, float(np.prod(hi - lo, axis=1).sum()), len(boxes))

    inner = paving.boxes(cd.PavingInOut.inner)
    bound = paving.boxes(cd.PavingInOut.bound)
    return arrays(inner + bound), arrays(inner)


def sosbox_run(beacon: BeaconData, min_size: float, truth: Any) -> tuple[BeaconResult, float]:
    opts = MapOptions.create(model=BoundedError(E), outlier_fraction=FRACTION, min_size=min_size)
    t0 = time.perf_counter()
    result = search_beacon(beacon, opts, truth)
    return result, time.perf_counter() - t0


def sosbox_union(result: BeaconResult) -> Paving:
    s = result.search
    assert s is not None
    alive = s.leaf_kinds != LEAF_KINDS.index("dead_end")
    lo, hi = s.leaves_lo[alive], s.leaves_hi[alive]
    return Paving(lo, hi, float(s.leaf_sizes[alive].sum()), int(alive.sum()))


def inside(points: np.ndarray, union: Paving, chunk: int = 256) -> np.ndarray:
    """Which points lie in some closed box of ``union``."""
    out = np.zeros(len(points), dtype=bool)
    for k in range(0, len(points), chunk):
        p = points[k : k + chunk, None, :]
        hit = np.all((union.lo[None] <= p) & (p <= union.hi[None]), axis=2)
        out[k : k + chunk] = hit.any(axis=1)
    return out


def violations(points: np.ndarray, beacon: BeaconData, margin: float) -> np.ndarray:
    """Ranges violated at each point; a range is satisfied only ``margin`` inside its band."""
    d = np.linalg.norm(points[:, None, :] - beacon.positions[None], axis=2)
    return np.sum(np.abs(d - beacon.ranges[None]) > E - margin, axis=1)


def centres(p: Paving, n: int, rng: np.random.Generator) -> np.ndarray:
    pick = rng.choice(p.n_boxes, size=min(n, p.n_boxes), replace=False)
    return (p.lo[pick] + p.hi[pick]) / 2


def med(xs: list[float]) -> str:
    return f"{statistics.median(xs):.3f} [{min(xs):.3f}]"


def yes(flag: bool) -> str:
    return "yes" if flag else "**no**"


def table(head: list[str], rows: list[list[str]]) -> None:
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print()


def compare(
    cd: Any,
    beacons: dict[str, BeaconData],
    truth: dict[str, tuple[float, ...]],
    eps: float,
    min_size: float,
    pairs: int,
    samples: int,
) -> None:
    times: dict[str, dict[str, list[float]]] = {
        b: {"codac": [], "sosbox": [], "search": [], "load": []} for b in beacons
    }
    # The initial box and q of each beacon, from one untimed sosbox run.
    start = {bid: sosbox_run(beacon, min_size, None)[0] for bid, beacon in beacons.items()}
    last: dict[str, tuple[BeaconResult, Any]] = {}
    for _ in range(pairs):
        for bid, beacon in beacons.items():
            slot = times[bid]
            slot["load"].append(load1())
            box, q = start[bid].initial_box, start[bid].outliers_tolerated
            paving, t_codac = codac_paving(cd, beacon, box, q, eps)
            result, t_sosbox = sosbox_run(beacon, min_size, truth[bid])
            slot["codac"].append(t_codac)
            slot["sosbox"].append(t_sosbox)
            slot["search"].append(result.elapsed)
            slot["load"].append(load1())
            last[bid] = (result, paving)

    print(
        f"**codac eps {eps:g} against sosbox min_size {min_size:g}: median of {pairs} "
        f"interleaved pairs [min]** (load now {loads()})\n"
    )
    speed_rows, area_rows, contain_rows = [], [], []
    rng = np.random.default_rng(2026)
    for bid, beacon in beacons.items():
        result, paving = last[bid]
        q = result.outliers_tolerated
        c_all, c_inner = codac_boxes(cd, paving)
        s_all = sosbox_union(result)
        slot = times[bid]
        ratio = statistics.median(slot["codac"]) / statistics.median(slot["sosbox"])
        speed_rows.append(
            [
                f"B{bid}",
                f"{len(beacon)}",
                f"{q}",
                med(slot["codac"]),
                med(slot["sosbox"]),
                med(slot["search"]),
                f"**{ratio:.1f}x**",
                f"{min(slot['load']):.2f}-{max(slot['load']):.2f}",
            ]
        )
        target = SPEED_TARGET[eps]
        verdicts.append(
            (
                f"sosbox >= {target:g}x faster than codac, B{bid}, eps {eps:g} / "
                f"min_size {min_size:g}",
                ratio >= target,
                f"{ratio:.1f}x (codac {statistics.median(slot['codac']):.3f} s, sosbox "
                f"{statistics.median(slot['sosbox']):.3f} s, load {min(slot['load']):.2f}-"
                f"{max(slot['load']):.2f})",
            )
        )
        pct = 100.0 * (s_all.area - c_all.area) / c_all.area
        hull = result.size if result.size is not None else float("nan")
        area_rows.append(
            [
                f"B{bid}",
                f"{c_all.area:.3f} ({c_inner.area:.3f} + {c_all.area - c_inner.area:.3f})",
                f"{c_inner.n_boxes} + {c_all.n_boxes - c_inner.n_boxes}",
                f"{s_all.area:.3f}",
                f"{s_all.n_boxes}",
                f"{pct:+.1f} %",
                f"{hull:.2f}",
            ]
        )
        verdicts.append(
            (
                f"sosbox outer area <= codac's + {AREA_TARGET_PCT:g} %, B{bid}, eps {eps:g}",
                pct <= AREA_TARGET_PCT,
                f"{s_all.area:.3f} m² against {c_all.area:.3f} m² ({pct:+.1f} %)",
            )
        )
        # Containment: truth, the other's centres, and provably consistent sample points.
        t = np.asarray([truth[bid]], dtype=np.float64)
        t_viol = int(violations(t, beacon, 0.0)[0])
        t_codac, t_sosbox = bool(inside(t, c_all)[0]), bool(inside(t, s_all)[0])
        from_sosbox = centres(s_all, samples, rng)
        from_codac = centres(c_all, samples, rng)
        s_in_c = inside(from_sosbox, c_all)
        c_in_s = inside(from_codac, s_all)
        points = np.vstack([from_sosbox, from_codac])
        sure = violations(points, beacon, MARGIN) <= q
        lost_codac = int(np.sum(sure & ~inside(points, c_all)))
        lost_sosbox = int(np.sum(sure & ~inside(points, s_all)))
        contain_rows.append(
            [
                f"B{bid}",
                f"{t_viol} / {q}",
                yes(t_codac),
                yes(t_sosbox),
                f"{s_in_c.mean():.2%} of {len(from_sosbox)}",
                f"{c_in_s.mean():.2%} of {len(from_codac)}",
                f"{int(sure.sum())}",
                f"{lost_codac} / {lost_sosbox}",
            ]
        )
        label = f"eps {eps:g}, B{bid}"
        if t_viol <= q and not t_sosbox:
            failures.append(f"{label}: truth (violates {t_viol} <= q) outside sosbox's union")
        if t_viol <= q and not t_codac:
            failures.append(f"{label}: truth (violates {t_viol} <= q) outside codac's union")
        if lost_sosbox:
            failures.append(f"{label}: {lost_sosbox} consistent points outside sosbox's union")
        if lost_codac:
            failures.append(f"{label}: {lost_codac} consistent points outside codac's union")

    table(
        [
            "beacon",
            "N",
            "q",
            "codac s (build + pave)",
            "sosbox s (search_beacon)",
            "sosbox search s",
            "codac / sosbox",
            "load 1 min",
        ],
        speed_rows,
    )
    table(
        [
            "beacon",
            "codac m² (inner + boundary)",
            "codac boxes (inner + boundary)",
            "sosbox union m²",
            "sosbox leaves",
            "sosbox vs codac",
            "sosbox best hull m²",
        ],
        area_rows,
    )
    table(
        [
            "beacon",
            "truth violates / q",
            "truth in codac",
            "truth in sosbox",
            "sosbox centres in codac",
            "codac centres in sosbox",
            "sampled points consistent",
            "of them outside codac / sosbox",
        ],
        contain_rows,
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=6, help="pairs per beacon at eps 0.1")
    parser.add_argument("--fine-pairs", type=int, default=3, help="pairs per beacon at eps 0.01")
    parser.add_argument("--samples", type=int, default=4000, help="centres sampled per paving")
    parser.add_argument("--beacons", nargs="*", default=list(ORDER), help="beacon ids")
    args = parser.parse_args()
    try:
        cd = importlib.import_module("codac")
    except ImportError:
        print('codac is not installed: pip install "codac>=2.1" (or pip install -e ".[bench]")')
        return 0
    d = plaza1()
    data = load_measurements(d.ranges)
    truth = load_truth(d.beacons)
    beacons = {b: data.beacon(b) for b in args.beacons}
    print(
        f"Plaza1 beacons {', '.join(beacons)}: E = {E:g} m, q = floor({FRACTION} N); codac "
        f"{getattr(cd, '__version__', '?')}, python {sys.version.split()[0]}, "
        f"load {loads()}\n"
    )
    wall0 = time.perf_counter()
    warm = next(iter(beacons.values()))
    warm = BeaconData(warm.id, warm.positions[::20], warm.ranges[::20])
    first, _ = sosbox_run(warm, 0.1, None)  # warm-up: imports, plugin registry
    codac_paving(cd, warm, first.initial_box, first.outliers_tolerated, 1.0)
    for (eps, min_size), pairs in zip(RESOLUTIONS, (args.pairs, args.fine_pairs), strict=True):
        compare(cd, beacons, truth, eps, min_size, pairs, args.samples)
    print("**Targets**\n")
    for name, met, numbers in sorted(verdicts, key=lambda v: "area" in v[0]):
        print(f"- {'MET' if met else 'NOT MET'}: {name}: {numbers}")
    print(f"\ntotal wall {time.perf_counter() - wall0:.0f} s, load {loads()}")
    if failures:
        print("\nSOUNDNESS FAILURES: " + "; ".join(failures))
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
