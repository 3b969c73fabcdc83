"""sosbox-range: range-only beacon mapping with sosbox.

Given robot positions and range measurements to static beacons, find for every
beacon a box guaranteed to contain it (tolerating a fraction of wrong ranges)::

    from sosbox_range import load_measurements, load_truth, map_beacons, plaza1

    data = plaza1()
    result = map_beacons(load_measurements(data.ranges), truth=load_truth(data.beacons),
                         outlier_fraction=0.1, error_bound=4.0, min_size=0.01)
    for b in result.beacons:
        print(b.id, b.box, b.size, b.contains_truth)

Names are imported lazily, so importing the package is cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sosbox.plugin_api import lazy_exports

if TYPE_CHECKING:
    from sosbox_range.estimators.registry import ESTIMATORS, EstimateResult, Estimator
    from sosbox_range.io.measurements import (
        BeaconData,
        Dataset,
        Measurements,
        Trajectory,
        bundled_dataset,
        interpolate_positions,
        load_measurements,
        load_timed_trajectory,
        load_trajectory,
        load_truth,
        plaza1,
    )
    from sosbox_range.mapping.batch import map_beacons
    from sosbox_range.mapping.options import MapOptions
    from sosbox_range.mapping.results import BeaconOutcome, BeaconResult, MappingResult
    from sosbox_range.mapping.search import map_beacon, search_beacon, search_beacon_split
    from sosbox_range.models.bounds import default_box
    from sosbox_range.models.families import build_family, family_name, family_parameters
    from sosbox_range.models.range_models import BoundedError, ExactRange, RangeModel
    from sosbox_range.parallel.workers import ProcessPerTask

__version__ = "0.1.0"

_LAZY = {
    "default_box": "sosbox_range.models.bounds",
    "ESTIMATORS": "sosbox_range.estimators.registry",
    "EstimateResult": "sosbox_range.estimators.registry",
    "Estimator": "sosbox_range.estimators.registry",
    "BeaconData": "sosbox_range.io.measurements",
    "Dataset": "sosbox_range.io.measurements",
    "Measurements": "sosbox_range.io.measurements",
    "bundled_dataset": "sosbox_range.io.measurements",
    "load_measurements": "sosbox_range.io.measurements",
    "load_trajectory": "sosbox_range.io.measurements",
    "Trajectory": "sosbox_range.io.measurements",
    "interpolate_positions": "sosbox_range.io.measurements",
    "load_timed_trajectory": "sosbox_range.io.measurements",
    "load_truth": "sosbox_range.io.measurements",
    "plaza1": "sosbox_range.io.measurements",
    "build_family": "sosbox_range.models.families",
    "family_name": "sosbox_range.models.families",
    "family_parameters": "sosbox_range.models.families",
    "BeaconResult": "sosbox_range.mapping.results",
    "MapOptions": "sosbox_range.mapping.options",
    "MappingResult": "sosbox_range.mapping.results",
    "map_beacon": "sosbox_range.mapping.search",
    "map_beacons": "sosbox_range.mapping.batch",
    "search_beacon": "sosbox_range.mapping.search",
    "search_beacon_split": "sosbox_range.mapping.search",
    "BeaconOutcome": "sosbox_range.mapping.results",
    "BoundedError": "sosbox_range.models.range_models",
    "ExactRange": "sosbox_range.models.range_models",
    "RangeModel": "sosbox_range.models.range_models",
    "ProcessPerTask": "sosbox_range.parallel.workers",
}

__all__ = [
    "ESTIMATORS",
    "BeaconData",
    "BeaconOutcome",
    "BeaconResult",
    "BoundedError",
    "Dataset",
    "EstimateResult",
    "Estimator",
    "ExactRange",
    "MapOptions",
    "MappingResult",
    "Measurements",
    "ProcessPerTask",
    "RangeModel",
    "Trajectory",
    "__version__",
    "build_family",
    "bundled_dataset",
    "default_box",
    "family_name",
    "family_parameters",
    "interpolate_positions",
    "load_measurements",
    "load_timed_trajectory",
    "load_trajectory",
    "load_truth",
    "map_beacon",
    "map_beacons",
    "plaza1",
    "search_beacon",
    "search_beacon_split",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, __all__)
