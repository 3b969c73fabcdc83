"""The reference paper's experiments, rerun: Tables 1-4 and the outlier sweep.

Runs, with the paper's settings (:mod:`sosbox_paper.paper`: the exact-range
model ``r^2 - |x - p|^2 = 0``, tolerated outliers 0 / 5 / 10 / 20 %, minimal
box area 0.01 m², quad split with the offset second pass), every scenario of
:mod:`sosbox_paper.scenarios` behind the paper's Tables 1-4
(:func:`run_tables`), then the outlier sweep of its Figures 10-11
(:func:`run_sweep`: position error of beacon 1 of Scenario 4 for 0-40 %
injected gross outliers, all methods).

Every search starts from the scenario's documented search box (the paper
starts "with a large initial box") and is guarded by ``time_budget`` and
``max_boxes``; a guard that fires is reported as ``unfinished``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sosbox_paper.outliers import inject_outliers
from sosbox_paper.paper import (
    BASELINE_METHODS,
    BOX_FIGURES,
    FRACTIONS,
    MIN_AREA,
    PAPER_TABLES,
    PaperRow,
)
from sosbox_paper.scenarios import NOISE_LEVELS, Scenario, make_scenario, scenario4
from sosbox_range.mapping.batch import map_beacons
from sosbox_range.mapping.results import BeaconOutcome, BeaconResult, MappingResult
from sosbox_range.models.families import build_family

__all__ = [
    "Reproduction",
    "ReproductionConfig",
    "SweepPanel",
    "SweepPoint",
    "TableRun",
    "ambiguous",
    "dilution_of_precision",
    "run_sweep",
    "run_tables",
    "searched",
]

Progress = Callable[[str], None]


def searched(result: MappingResult) -> tuple[BeaconResult, ...]:
    """The beacons of a sosbox mapping run (TypeError for a baseline's)."""
    out = tuple(b for b in result.beacons if isinstance(b, BeaconResult))
    if len(out) != len(result.beacons):
        raise TypeError(f"{result.source}: not a sosbox mapping result")
    return out


@dataclass(frozen=True)
class ReproductionConfig:
    """What to run.

    Attributes
    ----------
    quick
        The reduced run (CI): tolerated fractions 0 and 10 % only, a coarser
        sweep, sweep panel (a) only.
    fractions
        Tolerated outlier fractions of the table runs.
    sweep_fractions
        Injected outlier fractions of the sweep.
    panels
        Sweep panels: ``a`` (exact ranges + outliers, the paper's model) and
        ``b`` (Noise 1 + outliers, bounded-error model).
    time_budget, max_boxes
        Guards of every single-beacon search.
    """

    quick: bool = False
    fractions: tuple[float, ...] = FRACTIONS
    sweep_fractions: tuple[float, ...] = tuple(k / 20 for k in range(9))
    panels: tuple[str, ...] = ("a", "b")
    time_budget: float = 20.0
    max_boxes: int = 200_000

    @classmethod
    def create(cls, quick: bool = False) -> ReproductionConfig:
        """The full configuration, or the quick one."""
        if quick:
            return cls(True, (0.0, 0.10), (0.0, 0.1, 0.2, 0.3, 0.4), ("a",))
        return cls()


@dataclass(frozen=True)
class TableRun:
    """One row of our Tables 1-4: a scenario mapped at one tolerated fraction.

    ``cpu`` is the process CPU time of the run (all beacons, one process);
    ``paper`` the paper's row when it has one.
    """

    table: int
    scenario: Scenario
    fraction: float
    result: MappingResult
    cpu: float
    paper: PaperRow | None
    figure: str | None = None

    @property
    def noise(self) -> str:
        """``none``, ``noise1`` or ``noise2``."""
        return self.scenario.noise

    @property
    def beacons(self) -> tuple[BeaconResult, ...]:
        """Per-beacon results, in the scenario's beacon order (B1, B2, ...)."""
        return searched(self.result)

    def dop(self, k: int) -> float:
        """:func:`dilution_of_precision` of beacon ``k`` (0-based) at its true position."""
        bid = self.beacons[k].id
        return dilution_of_precision(self.scenario.beacon(bid)[0], self.scenario.truth[bid])

    def ambiguous(self, k: int) -> bool:
        """:func:`ambiguous` for beacon ``k`` (0-based)."""
        return ambiguous(self.beacons[k], self.dop(k))

    @property
    def all_contain_truth(self) -> bool:
        """Whether every beacon's box contains its true position."""
        return all(bool(b.contains_truth) for b in self.beacons)


#: Normalised DOP above which a beacon counts as weakly determined (ambiguous).
DOP_LIMIT = 4.0


def dilution_of_precision(positions: Any, beacon: Any) -> float:
    """Normalised geometric dilution of precision of a beacon seen from the robot positions.

    With unit bearings ``u_k = (x - p_k)/|x - p_k|`` and ``M = (1/N) sum_k u_k u_k^T``,
    ``DOP = sqrt(trace(M^-1))``: the position error per unit range error of a
    least-squares fit, times ``sqrt(N)``, so it measures the geometry alone.
    Bearings spread evenly around the beacon give ``sqrt(2 d)`` (2 in 2D);
    bearings within a narrow angle (a far beacon seen from a short path) give a
    large DOP: the consistent set is stretched along the ring of the ranges.
    """
    import numpy as np

    p = np.asarray(positions, dtype=np.float64)
    x = np.asarray(beacon, dtype=np.float64)
    u = x - p
    u /= np.maximum(np.linalg.norm(u, axis=1), 1e-12)[:, None]
    m = u.T @ u / u.shape[0]
    eig = np.linalg.eigvalsh(m)
    return float(np.sqrt(np.sum(1.0 / np.maximum(eig, 1e-300))))


def ambiguous(b: BeaconResult, dop: float) -> bool:
    """Whether exact ranges leave ``b`` undetermined at the min-size resolution.

    True when several separate clusters reached the min size (mirror images:
    status ``ambiguous``) or the geometry is weak (``dop > DOP_LIMIT``, see
    :func:`dilution_of_precision`), as for the ring and the two modes of the
    paper's Scenario 1.  Dead-end clusters do not count: with exact ranges a
    box none of whose children survived provably holds no consistent point.
    """
    return b.status == "ambiguous" or dop > DOP_LIMIT


@dataclass(frozen=True)
class SweepPoint:
    """All methods on one injected outlier fraction (beacon 1 unless told)."""

    fraction: float
    results: dict[str, BeaconOutcome]


@dataclass(frozen=True)
class SweepPanel:
    """The outlier sweep of Figure 10 (and the 20 % snapshot of Figure 11) on one base.

    Attributes
    ----------
    name
        ``a`` or ``b``.
    title
        What the panel shows.
    base
        The scenario the outliers are injected into.
    error_bound
        The sosbox model: 0 (exact ranges, the paper) or a bounded error.
    margin
        Added to the injected fraction to get the adaptive tolerated fraction.
    fixed
        The fixed tolerated fraction of the second sosbox curve.
    beacon
        The swept beacon (B1).
    points
        One per injected fraction; method keys ``sosbox`` (adaptive),
        ``sosbox-fixed`` and :data:`BASELINE_METHODS`.
    snapshot
        Method -> all beacons at 20 % injected outliers (Figure 11).
    """

    name: str
    title: str
    base: Scenario
    error_bound: float
    margin: float
    fixed: float
    beacon: str
    points: list[SweepPoint] = field(default_factory=list)
    snapshot: dict[str, MappingResult] = field(default_factory=dict)


@dataclass
class Reproduction:
    """Everything one ``sosbox reproduce`` run measured."""

    config: ReproductionConfig
    tables: list[TableRun]
    sweep: list[SweepPanel]
    elapsed: dict[str, float]
    files: list[Path] = field(default_factory=list)

    def runs(self, table: int) -> list[TableRun]:
        """The runs of one table, in report order."""
        return [r for r in self.tables if r.table == table]


def _map(
    scn: Scenario,
    cfg: ReproductionConfig,
    *,
    fraction: float,
    error_bound: float = 0.0,
    method: str = "sosbox",
    beacons: Sequence[str] | None = None,
    record: bool = False,
    method_options: dict[str, Any] | None = None,
) -> MappingResult:
    """Map ``scn`` (or some of its beacons) with the paper's settings."""
    return map_beacons(
        scn.to_measurements(),
        truth=scn.truth,
        beacons=beacons,
        box=scn.search_box,
        error_bound=error_bound,
        method=method,
        method_options=method_options or {},
        outlier_fraction=fraction,
        min_size=MIN_AREA,
        split="quad",
        fallback_split="offset",
        time_budget=cfg.time_budget,
        max_boxes=cfg.max_boxes,
        record_explored=record,
    )


def run_tables(cfg: ReproductionConfig, progress: Progress | None = None) -> list[TableRun]:
    """Run every scenario configuration of Tables 1-4 at every ``cfg.fractions``.

    The paper prints some of these rows only; the others have no paper value.
    ``cpu`` is the process time of the mapping call; the one-off sympy
    derivation of the family's Gram template and a warm-up run (imports,
    plugin registry) are done before, untimed.
    """
    build_family("range2d")  # derive the Gram template once, outside the timed runs
    _map(make_scenario("scenario1"), cfg, fraction=0.0)  # warm-up: imports, plugin registry
    runs: list[TableRun] = []
    for table, (name, paper) in PAPER_TABLES.items():
        for noise in NOISE_LEVELS[name]:
            scn = make_scenario(name, noise)
            for frac in cfg.fractions:
                figure = BOX_FIGURES.get((name, noise, frac))
                started = time.process_time()
                result = _map(scn, cfg, fraction=frac, record=figure is not None)
                cpu = time.process_time() - started
                run = TableRun(
                    table, scn, frac, result, cpu, paper.get((noise, frac)), figure and figure[0]
                )
                runs.append(run)
                if progress is not None:
                    areas = ", ".join(
                        "-" if b.size is None else f"{b.size:.3g}" for b in result.beacons
                    )
                    progress(
                        f"table {table} {scn.label:<17} {100 * frac:4.0f} %  areas [{areas}]  "
                        f"truth {'yes' if run.all_contain_truth else 'NO '}  {cpu:6.2f} s"
                    )
    return runs


def _panels(cfg: ReproductionConfig) -> list[SweepPanel]:
    panels = {
        "a": lambda: SweepPanel(
            "a",
            "Scenario 4, exact ranges + injected outliers; sosbox: exact-range model, "
            "tolerated = injected",
            scenario4("none"),
            0.0,
            0.0,
            0.20,
            "0",
        ),
        "b": lambda: SweepPanel(
            "b",
            "Scenario 4, Noise 1 + injected outliers; sosbox: bounded error ±4 m (about 3 sigma), "
            "tolerated = injected + 2 %",
            scenario4("noise1"),
            4.0,
            0.02,
            0.22,
            "0",
        ),
    }
    return [panels[p]() for p in cfg.panels]


def _all_methods(
    scn: Scenario,
    cfg: ReproductionConfig,
    panel: SweepPanel,
    fraction: float,
    beacons: Sequence[str] | None,
) -> dict[str, MappingResult]:
    """Every method on ``scn``: sosbox (adaptive and fixed tolerance) and the baselines."""
    adaptive = min(fraction + panel.margin, 0.95)
    out = {
        "sosbox": _map(scn, cfg, fraction=adaptive, error_bound=panel.error_bound, beacons=beacons),
    }
    if abs(panel.fixed - adaptive) > 1e-12:
        out["sosbox-fixed"] = _map(
            scn, cfg, fraction=panel.fixed, error_bound=panel.error_bound, beacons=beacons
        )
    else:
        out["sosbox-fixed"] = out["sosbox"]
    for method in BASELINE_METHODS:
        if method == "robust-lm":
            continue
        out[method] = _map(scn, cfg, fraction=0.0, method=method, beacons=beacons)
    # robust LM started from the adaptive sosbox box centre, beacon by beacon
    robust: list[BeaconOutcome] = []
    for b in out["sosbox"].beacons:
        start = b.estimate if b.estimate is not None else out["trilat"].beacon(b.id).estimate
        res = _map(
            scn,
            cfg,
            fraction=0.0,
            method="robust-lm",
            beacons=[b.id],
            method_options={"x0": list(start or ())},
        )
        robust.extend(res.beacons)
    first = out["sosbox"]
    out["robust-lm"] = MappingResult(
        first.source,
        first.dim,
        first.options,
        tuple(robust),
        sum(r.elapsed for r in robust),
        sum(r.elapsed for r in robust),
    )
    return out


def run_sweep(cfg: ReproductionConfig, progress: Progress | None = None) -> list[SweepPanel]:
    """The outlier sweep (Figure 10) and the 20 % snapshot (Figure 11)."""
    panels = _panels(cfg)
    for panel in panels:
        for frac in cfg.sweep_fractions:
            scn = inject_outliers(panel.base, frac)
            res = _all_methods(scn, cfg, panel, frac, [panel.beacon])
            point = SweepPoint(frac, {m: r.beacons[0] for m, r in res.items()})
            panel.points.append(point)
            if progress is not None:
                errs = "  ".join(
                    f"{m} {'-' if b.error is None else f'{b.error:.2f}'}"
                    for m, b in point.results.items()
                )
                progress(f"sweep ({panel.name}) {100 * frac:3.0f} % outliers  error [m]: {errs}")
        scn = inject_outliers(panel.base, 0.20)
        panel.snapshot.update(_all_methods(scn, cfg, panel, 0.20, None))
    return panels
