"""The plan prepares each beacon's search once; the search uses it only when it fits."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import synthetic

from sosbox.plugin_api import Settings
from sosbox_range import BeaconData, MapOptions, Measurements
from sosbox_range.mapping.passes import (
    PlannedBeacon,
    prepare_search,
    search_pass,
    with_model_resolution,
)
from sosbox_range.mapping.plan import plan_mapping
from sosbox_range.models.range_models import BoundedError, ScaledRange

BEACON = np.array([3.0, -2.0])


def _beacon() -> BeaconData:
    pos = synthetic.circle(n=24)
    return BeaconData("b", pos, synthetic.ranges(pos, BEACON))


def _options(**model: float) -> MapOptions:
    m = ScaledRange(0.05) if model.get("scale") else BoundedError(0.05)
    return MapOptions(Settings(min_size=0.5), model=m, range_scale=model.get("known"))


def test_the_plan_prepares_what_the_search_would() -> None:
    for options in (_options(), _options(scale=1.0), _options(known=1.01)):
        plan = plan_mapping(Measurements("s", 2, (_beacon(),)), options)
        planned = plan.data.beacons[0]
        assert isinstance(planned, PlannedBeacon) and planned.prepared is not None
        data = replace(_beacon(), ranges=_beacon().ranges * (options.range_scale or 1.0))
        settings = with_model_resolution(options.settings, options.model, 2)
        fresh = prepare_search(data, options, settings.budget(len(data)), settings)
        got = planned.prepared
        for a, b in [(got.lo, fresh.lo), (got.hi, fresh.hi), (got.local_lo, fresh.local_lo)]:
            assert np.array_equal(a, b)
        assert np.array_equal(got.local.parameters, fresh.local.parameters)
        assert got.fits(data, options, settings)


def test_a_search_from_prepared_inputs_equals_one_without() -> None:
    options = _options(scale=1.0)
    planned = plan_mapping(Measurements("s", 2, (_beacon(),)), options).data.beacons[0]
    settings = with_model_resolution(options.settings, options.model, 2)
    kept = search_pass(planned, options, settings, tuple(BEACON))
    plain = search_pass(_beacon(), options, settings, tuple(BEACON))
    assert (kept.box, kept.clusters, kept.leaves, kept.status) == (
        plain.box,
        plain.clusters,
        plain.leaves,
        plain.status,
    )
    assert kept.contains_truth


def test_inputs_that_do_not_fit_are_prepared_again() -> None:
    options = _options()
    planned = plan_mapping(Measurements("s", 2, (_beacon(),)), options).data.beacons[0]
    assert isinstance(planned, PlannedBeacon) and planned.prepared is not None
    settings = with_model_resolution(options.settings, options.model, 2)
    fewer = replace(planned, positions=planned.positions[:12], ranges=planned.ranges[:12])
    assert not planned.prepared.fits(fewer, options, settings)  # replace kept the old inputs
    wider = replace(settings, outlier_fraction=0.2)
    assert not planned.prepared.fits(planned, options, wider)  # another budget, another box
    result = search_pass(fewer, options, settings, tuple(BEACON))
    expected = search_pass(replace(_beacon(), positions=fewer.positions, ranges=fewer.ranges),
                           options, settings, tuple(BEACON))  # fmt: skip
    assert result.initial_box == expected.initial_box and result.box == expected.box
    assert result.n_measurements == 12 and result.contains_truth


def test_a_tuned_budget_keeps_no_inputs() -> None:
    options = MapOptions(Settings(min_size=0.5), 0.05, auto_outliers=4.0)
    planned = plan_mapping(Measurements("s", 2, (_beacon(),)), options).data.beacons[0]
    assert isinstance(planned, PlannedBeacon) and planned.prepared is None
