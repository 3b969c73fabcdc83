"""Containment sweep, fast tier: the true beacon is always inside the paving.

One instance per combination of instance kind, outlier kind, dimension and
model (192 instances, a few seconds), from the generator the full sweep
``benchmarks/bench_containment.py`` also uses (12 seeds per combination).
Exact data: containment is checked with ``tol = 0`` (see
``adversarial_instances``).  A failure message carries the reproducer.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from adversarial_instances import (
    KINDS,
    OUTLIER_KINDS,
    Case,
    check_result,
    make_instance,
    parse_case,
    run_instance,
    search_instance,
    sweep_cases,
)

#: The seed of the fast tier (the benchmark's default sweep uses seeds 0..11).
SEED = 0
CASES = sweep_cases([SEED])


@pytest.mark.parametrize("case", CASES, ids=[c.label for c in CASES])
def test_truth_is_contained(case: Case) -> None:
    inst = make_instance(case)
    outcome = run_instance(inst)
    assert outcome.ok, "\n".join([*outcome.failures, inst.describe()])


def test_sweep_covers_every_kind() -> None:
    assert {c.kind for c in CASES} == set(KINDS)
    assert {c.outlier_kind for c in CASES} == set(OUTLIER_KINDS)
    assert 150 <= len(CASES) <= 250


@pytest.mark.parametrize("case", CASES[:48], ids=[c.label for c in CASES[:48]])
def test_instances_are_exact_and_reproducible(case: Case) -> None:
    """The truth is consistent with every inlier; the label rebuilds the same instance."""
    inst = make_instance(case)
    again = make_instance(parse_case(case.label))
    assert np.array_equal(inst.positions, again.positions)
    assert np.array_equal(inst.ranges, again.ranges)
    assert len(inst.outlier_rows) <= inst.budget
    inliers = np.setdiff1d(np.arange(inst.n), inst.outlier_rows)
    for point in [inst.truth] + ([] if inst.mirror is None else [inst.mirror]):
        d = np.linalg.norm(inst.positions[inliers] - point, axis=1)
        # Lattice data: every operation here is exact, so is the comparison.
        assert np.all(np.abs(d - inst.ranges[inliers]) <= inst.error_bound)
    if case.outlier_kind != "none" and inst.budget:
        assert inst.outlier_rows


@pytest.mark.parametrize("label", ["random/decoy/2/exact/0", "collinear/none/3/bounded/0"])
def test_checker_reports_a_point_outside_the_paving(label: str) -> None:
    """A negative control: the check is not vacuous."""
    inst = make_instance(parse_case(label))
    result, _ = search_instance(inst)
    assert check_result(inst, result) == []
    moved = replace(inst, truth=inst.truth + 1e3 * inst.unit)
    assert any("is in no leaf" in f for f in check_result(moved, result))
    if inst.mirror is not None:
        moved = replace(inst, mirror=inst.mirror - 1e3 * inst.unit)
        assert any("mirror" in f for f in check_result(moved, result))
