"""Soundness of the settings a beacon's data choose: ``--model scale --error-bound auto``.

The pipeline chooses the band ``E``, the leaf and scale resolution and the
budget ``tolerated`` from each beacon's own ranges, then tightens and fits a
point.  Its guarantee is conditional: every ``(x, s)`` with ``s`` in the scale
interval that violates at most ``tolerated`` ranges of band ``E`` lies in a
surviving leaf and in a surviving cluster.  On seeded random beacons (2D and
3D, a few dozen ranges, bounded noise, a scale ``s0`` in ``[0.85, 1.15]``,
some gross outliers) the true ``(x, s0)`` is counted independently
(:mod:`chosen_checks`, numpy) at the chosen ``E``; whenever the condition
holds the truth must be kept.  The bracket ``[c_lo, c_hi]`` of the budget is
checked against a brute-force grid (``c_lo`` certified below every count,
``c_hi`` the count at its witness point).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cache

import numpy as np
import pytest
from chosen_checks import (
    auto_options,
    fewest_over_scale,
    grid,
    membership,
    violated_at,
)
from numpy.typing import NDArray

from sosbox_range import BeaconData
from sosbox_range.mapping.budget import tuned_budget
from sosbox_range.mapping.choices import choose_for_beacon
from sosbox_range.mapping.passes import with_model_resolution
from sosbox_range.mapping.results import BeaconResult
from sosbox_range.mapping.search import search_beacon

FloatArray = NDArray[np.float64]

#: The truth's count uses a band this much narrower (relatively): a range on the
#: band's edge counts as violated, so the condition is never met by rounding alone.
NARROWER = 1e-9


@dataclass(frozen=True)
class Case:
    """One seeded beacon: ``dim``, ``seed``, whether the final tightening runs."""

    dim: int
    seed: int
    tighten: bool = True

    @property
    def label(self) -> str:
        return f"{self.dim}d-seed{self.seed}{'' if self.tighten else '-no-tighten'}"


@dataclass(frozen=True)
class Instance:
    """The data of a :class:`Case` and what the generator knows: truth, scale, outliers."""

    data: BeaconData
    truth: FloatArray
    scale: float
    gross: int


def make_instance(case: Case) -> Instance:
    """A beacon with ``24..40`` ranges ``r = (d + n) / s0``, ``|n| <= a``, some gross outliers.

    The noise ``n`` is uniform in ``[-a, a]`` or a normal clipped at ``2.5``
    sigma (``a`` 0.05..0.4 m); robots are spread over 30 x 30 m (3D: 10 m of
    height) around a beacon near the centre; every other beacon has 1..4 of
    its ranges replaced by a gross outlier (0.5..40 m, or 2..10 m long).
    """
    rng = np.random.default_rng([case.dim, case.seed])
    n = int(rng.integers(24, 41))
    half = np.array([15.0, 15.0, 5.0][: case.dim])
    positions = rng.uniform(-half, half, (n, case.dim))
    truth = rng.uniform(-half / 3, half / 3)
    scale = float(rng.uniform(0.85, 1.15))
    a = float(rng.uniform(0.05, 0.4))
    if rng.random() < 0.5:
        noise = rng.uniform(-a, a, n)
    else:
        noise = np.clip(rng.normal(0.0, a / 2.5, n), -a, a)
    d = np.linalg.norm(positions - truth, axis=1)
    ranges = np.maximum((d + noise) / scale, 0.05)
    gross = int(rng.integers(1, 5)) if case.seed % 2 else 0
    rows = rng.choice(n, gross, replace=False)
    long = rng.random(gross) < 0.5
    ranges[rows] = np.where(
        long, ranges[rows] + rng.uniform(2.0, 10.0, gross), rng.uniform(0.5, 40.0, gross)
    )
    return Instance(BeaconData(f"b{case.seed}", positions, ranges), truth, scale, gross)


@cache
def mapped(case: Case) -> tuple[Instance, BeaconResult]:
    inst = make_instance(case)
    opts = auto_options(tighten=case.tighten)
    return inst, search_beacon(inst.data, opts, truth=tuple(inst.truth))


def truth_count(inst: Instance, e: float) -> int:
    """Ranges the true ``(x, s0)`` violates at band ``e`` (an edge range counts as violated)."""
    data = inst.data
    point = inst.truth[None, :]
    return int(violated_at(point, inst.scale, data.positions, data.ranges, e * (1 - NARROWER))[0])


def chosen_settings(inst: Instance) -> tuple[float, int | None]:
    """The band and the budget the pipeline chooses, without its final search."""
    opts = auto_options()
    choice = choose_for_beacon(inst.data, opts.model, opts.settings, opts.choose)
    opts = replace(opts, model=choice.model, settings=choice.settings, choose=frozenset())
    settings = with_model_resolution(choice.settings, choice.model, inst.data.dim)
    info, _ = tuned_budget(inst.data, opts, settings)
    return choice.model.error_bound, info["tolerated"]


#: Most beacons without the final tightening (``--no-tighten``, a second or less each), a
#: few with it (several seconds each: the tightening searches up to 200 000 fine boxes).
#: In 3D the tightening mostly runs into its box guard (and is dropped) after 5-10 s:
#: ``benchmarks/bench_chosen_soundness.py`` covers it.
CASES_2D = [Case(2, seed, tighten=False) for seed in range(12)] + [Case(2, s) for s in (12, 14)]
CASES_3D = [Case(3, seed, tighten=False) for seed in range(7)]
CASES = CASES_2D + CASES_3D


@pytest.mark.parametrize("case", CASES, ids=[c.label for c in CASES])
def test_the_truth_is_kept_whenever_it_meets_the_chosen_settings(case: Case) -> None:
    inst, res = mapped(case)
    data = inst.data
    assert res.chosen is not None and res.budget is not None, res.message
    if res.budget["tolerated"] is None:  # a guard stopped the first pass: nothing claimed
        assert res.status == "unfinished" and res.box is None and not res.clusters
        return
    e = res.chosen["error_bound"]["value"]
    tolerated = res.budget["tolerated"]
    # A final pass stopped by a guard keeps its unfinished leaves: still a sound paving.
    assert res.status in {"ok", "ambiguous", "unfinished"}, f"{case.label}: {res.message}"
    assert tolerated == res.outliers_tolerated
    count = truth_count(inst, e)
    if count <= tolerated:
        kept = membership(res, np.array([[*inst.truth, inst.scale]]))
        assert kept.in_leaf[0], f"{case.label}: truth (count {count} <= {tolerated}) in no leaf"
        assert kept.in_cluster[0], f"{case.label}: truth in no surviving cluster"
    # The scale interval certified holds every s of a kept point, the truth's among them.
    if count <= tolerated:
        lo, hi = res.unknowns["s"]
        assert lo <= inst.scale <= hi
    assert res.search is not None and res.search.outliers_tolerated == tolerated
    assert np.all(data.ranges > 0)


@pytest.mark.parametrize("case", CASES, ids=[c.label for c in CASES])
def test_the_budget_bracket_agrees_with_the_brute_force(case: Case) -> None:
    """``c_hi`` is the count at its witness; ``c_lo`` is below every count on a grid."""
    inst, res = mapped(case)
    data = inst.data
    assert res.budget is not None and res.chosen is not None
    e = res.chosen["error_bound"]["value"]
    # The choices alone (what the condition test counts) are those of the whole pipeline.
    assert chosen_settings(inst) == (e, res.budget["tolerated"])
    c_lo, c_hi, witness = res.budget["c_lo"], res.budget["c_hi"], res.budget["witness"]
    if c_hi is None:  # the first pass was stopped by a guard: no bracket
        assert res.status == "unfinished" and res.budget["tolerated"] is None
        return
    x = np.array([witness["x"]])
    assert witness["count"] == c_hi
    assert int(fewest_over_scale(x, data.positions, data.ranges, e)[0]) == c_hi
    assert witness["s"] is not None
    assert int(violated_at(x, witness["s"], data.positions, data.ranges, e)[0]) == c_hi
    assert c_lo <= c_hi
    # A grid of 0.5 E around the witness and the truth, 6 E either side.
    step = e / 2
    points = np.vstack([grid(c - 6 * e, c + 6 * e, step) for c in (x[0], inst.truth)])
    counts = fewest_over_scale(points, data.positions, data.ranges, e)
    assert c_lo <= counts.min(), f"{case.label}: c_lo {c_lo} > grid fewest {counts.min()}"


@pytest.mark.parametrize("case", CASES_2D, ids=[c.label for c in CASES_2D])
def test_no_consistent_grid_point_lies_outside_the_surviving_paving(case: Case) -> None:
    """Every grid point with some ``s`` violating at most ``tolerated`` ranges is kept."""
    inst, res = mapped(case)
    data = inst.data
    assert res.status in {"ok", "ambiguous"}, f"{case.label}: {res.status} {res.message}"
    assert res.budget is not None and res.chosen is not None and res.hull is not None
    e, tolerated = res.chosen["error_bound"]["value"], res.budget["tolerated"]
    lo, hi = np.asarray(res.hull[0]), np.asarray(res.hull[1])
    margin = 0.5 * (hi - lo) + 2 * e
    extent = float(np.max(hi - lo + 2 * margin))
    points = grid(lo - margin, hi + margin, max(min(e / 4, extent / 60), extent / 200))
    counts = fewest_over_scale(points, data.positions, data.ranges, e * (1 - NARROWER))
    consistent = points[counts <= tolerated]
    assert consistent.shape[0] > 0, f"{case.label}: the grid misses the consistent set"
    kept = membership(res, consistent)
    assert np.all(kept.in_leaf), f"{case.label}: {consistent[~kept.in_leaf][:3]} in no leaf"
    assert np.all(kept.in_cluster)


@pytest.mark.parametrize("cases", [CASES_2D, CASES_3D], ids=["2d", "3d"])
def test_the_condition_holds_on_most_beacons(cases: list[Case]) -> None:
    """The conditional guarantee is not vacuous here: most truths meet the chosen settings.

    Only the choices are made (band, resolution, first pass and budget), not
    the final search, so this test stays fast.  A first pass stopped by a
    guard (no budget) counts as not met.
    """
    met = []
    for case in cases:
        inst = make_instance(case)
        e, tolerated = chosen_settings(inst)
        met.append(tolerated is not None and truth_count(inst, e) <= tolerated)
    assert sum(met) >= 0.7 * len(cases), f"the condition held on {sum(met)} of {len(cases)}"


def test_the_membership_check_reports_a_point_that_was_pruned() -> None:
    """A negative control: the checks above can fail."""
    inst, res = mapped(CASES_2D[2])
    assert res.hull is not None
    far = np.array([[*(np.asarray(res.hull[1]) + 1.0), inst.scale]])
    kept = membership(res, far)
    assert not kept.in_leaf[0] and not kept.in_cluster[0]
    other_scale = membership(res, np.array([[*inst.truth, 1.2 if inst.scale < 1.0 else 0.8]]))
    assert not other_scale.in_leaf[0]
