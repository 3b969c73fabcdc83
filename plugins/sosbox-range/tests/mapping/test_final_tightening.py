"""The final tightening and the per-beacon deadline of ``--outliers auto``."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import synthetic

from sosbox.plugin_api import SearchResult, search
from sosbox_range import BeaconData, MapOptions
from sosbox_range.mapping import deadline
from sosbox_range.mapping.budget import search_tuned
from sosbox_range.mapping.passes import with_model_resolution
from sosbox_range.models.range_models import ScaledRange

BEACON = np.array([0.7, -1.3])
E = 0.3
MODEL = ScaledRange(E, scale_resolution=0.01)


def data(outliers: int = 2) -> BeaconData:
    pos = synthetic.circle(30)
    rng = np.random.default_rng(3)
    r = (synthetic.ranges(pos, BEACON) + rng.uniform(-0.1, 0.1, 30)) / 1.05
    r[:outliers] += 5.0
    return BeaconData("b", pos, r)


def tuned(tighten: bool, run: Any = search, **settings: Any) -> Any:
    opts = MapOptions.create(
        model=MODEL, auto_outliers=1.0, min_size=0.04, box=((-3, -4), (3, 2)), **settings
    )
    s = with_model_resolution(opts.settings, MODEL, 2)
    return search_tuned(data(), opts, s, tuple(BEACON), run=run, tighten=tighten)


def inside(box: Any, other: Any) -> bool:
    return bool(np.all(np.asarray(box[0]) >= other[0]) and np.all(np.asarray(box[1]) <= other[1]))


def test_tightened_box_is_inside_the_untightened_one_and_keeps_the_truth() -> None:
    plain, tight = tuned(False), tuned(True)
    assert plain.tightening is None and plain.contains_truth
    assert tight.tightening["done"] and tight.contains_truth and tight.status == "ok"
    assert inside(tight.box, plain.box) and tight.size < plain.size
    assert tight.tightening["before"] == plain.size and tight.tightening["after"] == tight.size
    assert tight.outliers_tolerated == plain.outliers_tolerated
    assert tight.leaves == tight.search.n_leaves and tight.stats["boxes_evaluated"] > 0


def test_no_grid_point_within_the_budget_lies_outside_the_tightened_paving() -> None:
    tight = tuned(True)
    b = data()
    axis = np.arange(-1.0, 1.0001, 0.04)
    xs, ys = np.meshgrid(BEACON[0] + axis, BEACON[1] + axis, indexing="ij")
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    s = np.linspace(0.8, 1.2, 201)
    d = np.linalg.norm(pts[:, None, :] - b.positions[None, :, :], axis=2)
    bad = (np.abs(s[None, :, None] * b.ranges[None, None, :] - d[:, None, :]) > E).sum(axis=2)
    i, j = np.nonzero(bad <= tight.outliers_tolerated)
    assert i.size > 0
    consistent = np.column_stack([pts[i], s[j]])
    lo_l, hi_l = tight.search.leaves_lo, tight.search.leaves_hi
    for chunk in np.array_split(consistent, max(1, consistent.shape[0] // 256)):
        held = (chunk[:, None, :] >= lo_l[None] - 1e-9) & (chunk[:, None, :] <= hi_l[None] + 1e-9)
        assert np.all(held.all(axis=2).any(axis=1))
    lo, hi = tight.box
    assert np.all((pts[i] >= np.asarray(lo) - 1e-9) & (pts[i] <= np.asarray(hi) + 1e-9))


def test_a_tiny_time_budget_stops_the_beacon_without_a_box() -> None:
    started = time.perf_counter()
    res = tuned(True, time_budget=1e-3)
    assert time.perf_counter() - started < 5.0
    assert res.status == "unfinished" and res.box is None and res.stop_reason == "time_budget"


def test_the_tightening_is_skipped_when_no_time_is_left() -> None:
    calls = []

    def slow(*args: Any, **kwargs: Any) -> SearchResult:
        result = search(*args, **kwargs)
        calls.append(kwargs["settings"].time_budget)
        if len(calls) == 2:  # the final pass: spend the rest of the budget
            time.sleep(max(kwargs["settings"].time_budget, 0.0) + 0.05)
        return result

    res = tuned(True, run=slow, time_budget=1.5)
    assert len(calls) == 2 and all(t is not None and t <= 1.5 for t in calls)
    assert res.tightening["done"] is False and "time" in res.tightening["skipped"]
    assert res.status == "ok" and res.contains_truth and res.stop_reason == "exhausted"


def test_an_exploding_paving_stops_early_with_a_hint(monkeypatch: Any) -> None:
    monkeypatch.setattr(deadline, "MAX_PASS_BOXES", 30)
    res = tuned(True)
    assert res.status == "unfinished" and res.box is None and res.stop_reason == "max_boxes"
    assert "--error-bound" in res.message and "--min-size" in res.message
    assert res.stats["boxes_evaluated"] <= 30
