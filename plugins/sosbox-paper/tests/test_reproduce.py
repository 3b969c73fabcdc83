"""The quick reproduction runs, writes its report, and its claims hold."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from golden_reproduction import DIGEST, digest, environment
from paper_support import Run

from sosbox_paper.paper import MIN_AREA
from sosbox_paper.reproduce import reproduce
from sosbox_paper.runs import Reproduction

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[Reproduction, Path]:
    out = tmp_path_factory.mktemp("reproduction")
    return reproduce(out, quick=True), out


def test_quick_writes_everything(quick: tuple[Reproduction, Path]) -> None:
    # Its speed is a benchmark figure (the command prints its total), not a test.
    repro, out = quick
    names = {p.name for p in repro.files}
    for name in (
        "report.md",
        "results.json",
        "fig02_scenario1.png",
        "fig03_scenario2.png",
        "fig04-05_scenario3_noise1_0.png",
        "fig06_scenario3_noise1_10.png",
        "fig07-08_scenario4_noise1_10.png",
        "fig09_scenario4_noise2_10.png",
        "fig10_outlier_sweep.png",
        "fig11a_estimates.png",
    ):
        assert name in names
        assert (out / name).is_file()
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == PNG
    assert not list(out.glob("*.tmp"))
    data = json.loads((out / "results.json").read_text())
    assert data["quick"] is True
    assert {t["table"] for t in data["tables"]} == {1, 2, 3, 4}
    text = (out / "report.md").read_text()
    for heading in ("Table 1", "Table 2", "Table 3", "Table 4", "Figure 10", "Figure 11"):
        assert f"## {heading}" in text
    assert "31.64" in text and "816.4" in text  # the paper's numbers are beside ours
    for p in repro.files:
        if p.suffix == ".png":
            assert f"]({p.name})" in text


def test_quick_results_are_bit_identical_to_the_recorded_run(
    quick: tuple[Reproduction, Path],
) -> None:
    _, out = quick
    assert digest(out / "results.json") == DIGEST, environment()


def test_noise_free_boxes_hold_the_truth_and_are_small(
    quick: tuple[Reproduction, Path],
) -> None:
    repro, _ = quick
    clean = [r for r in repro.tables if r.noise == "none"]
    assert {r.table for r in clean} == {1, 2, 3, 4}
    for r in clean:
        assert r.all_contain_truth, r.scenario.label
    ambiguous = set()
    for r in (r for r in clean if r.fraction == 0.0):
        for k, b in enumerate(r.beacons):
            assert b.box is not None and b.stop_reason == "exhausted"
            if r.ambiguous(k):
                ambiguous.add((r.table, k))
                continue
            # one or two leaves at the min area; their hull is at most 2 x min area
            # unless the two meet at a corner (the truth on it): then 4 x
            best = b.clusters[0]
            assert best.support <= 2
            assert b.search is not None
            assert all(b.search.leaf_sizes[i] <= MIN_AREA for i in best.leaves)
            assert b.size is not None and b.size <= 4 * MIN_AREA
            if r.table in (3, 4):  # the many-range scenarios: at most 2 x min area
                assert b.size <= 2 * MIN_AREA
    # only Scenario 1 (5 ranges per beacon from a 4 m arc) is ambiguous
    assert ambiguous == {(1, 0), (1, 1), (1, 2)}


def test_noisy_exact_model_dead_ends_like_the_paper(
    quick: tuple[Reproduction, Path],
) -> None:
    repro, _ = quick
    for r in repro.tables:
        if r.noise != "none" and r.fraction == 0.0:
            assert all(b.status == "dead_end" for b in r.beacons)
            assert all((b.size or 0) > 2 * MIN_AREA for b in r.beacons)


def test_sweep_sosbox_keeps_the_truth_while_trilat_degrades(
    quick: tuple[Reproduction, Path],
) -> None:
    repro, _ = quick
    panel = next(p for p in repro.sweep if p.name == "a")
    fractions = [p.fraction for p in panel.points]
    assert fractions[0] == 0.0 and fractions[-1] == pytest.approx(0.4)
    for p in panel.points:
        adaptive = p.results["sosbox"]
        assert adaptive.contains_truth, p.fraction  # tolerated = injected: guaranteed
        assert adaptive.error is not None and adaptive.error < 0.1
        if p.fraction <= panel.fixed + 1e-9:  # up to the fixed tolerated fraction
            fixed = p.results["sosbox-fixed"]
            assert fixed.contains_truth and fixed.error is not None and fixed.error < 0.1
    trilat = [p.results["trilat"].error for p in panel.points]
    assert all(e is not None for e in trilat)
    assert trilat[0] < 1e-6  # exact ranges without outliers
    assert trilat[-1] > 1.0 and trilat[-1] > trilat[1]  # grows with the outliers
    assert max(p.results["trilat"].error for p in panel.points) > 10 * max(
        p.results["sosbox"].error for p in panel.points
    )
    snapshot = panel.snapshot["sosbox"]
    assert all(b.contains_truth for b in snapshot.beacons)  # Figure 11: every beacon


def test_reproduce_command_is_registered(sosbox_cli: Callable[..., Run]) -> None:
    run = sosbox_cli("reproduce", "--help")
    assert run.returncode == 0, run.stderr
    assert "--quick" in run.stdout and "--out" in run.stdout


def test_hooks_import_nothing_heavy() -> None:
    code = (
        "import sys; import sosbox_paper.hooks as h; h.sosbox_cli_commands(); "
        "print(sorted(m for m in ('sympy', 'matplotlib', 'sosbox_paper.runs') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_report_prose_comes_from_the_packaged_template(
    quick: tuple[Reproduction, Path],
) -> None:
    from sosbox_paper.report import template

    _, out = quick
    text = (out / "report.md").read_text()
    prose = template("report").template
    for line in prose.splitlines():
        if line and "$" not in line:  # every fixed line of the template is in the report
            assert line in text, line
    assert "$" not in text  # every placeholder was filled
