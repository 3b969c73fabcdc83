"""The checked plan of a mapping: the options, the beacons and their truth, checked once.

:func:`plan_mapping` checks everything that can be checked before a search
(registry names, the box's dimension, the method's options, the backend and
its options, each beacon's measurements and resolution) and prepares each
beacon's search once; what runs a :class:`MapPlan`
(:func:`~sosbox_range.mapping.batch.run_plan`) trusts it and starts from those inputs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

from sosbox.plugin_api import (
    ConfigError,
    PluginError,
    Settings,
    get_registry,
    make_backend,
)
from sosbox_range.estimators.registry import get_estimator
from sosbox_range.io.measurements import Measurements, match_truth
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.passes import plan_beacon

__all__ = ["MapPlan", "check_names", "plan_mapping"]


@dataclass(frozen=True)
class MapPlan:
    """A mapping checked before any search (built by :func:`plan_mapping`).

    Attributes
    ----------
    source, dim
        The measurements' source and dimension.
    options
        The mapping options.
    data
        The beacons to map, in order, each a
        :class:`~sosbox_range.mapping.passes.PlannedBeacon` (its search prepared).
    truths
        Each mapped beacon's true position (None: not given).
    """

    source: str
    dim: int
    options: MapOptions
    data: Measurements
    truths: Mapping[str, tuple[float, ...] | None]

    def only(self, ids: Sequence[str]) -> MapPlan:
        """The plan of the beacons ``ids`` of this one (checked already)."""
        keep = [str(i) for i in ids]
        return replace(self, data=self.data.select(keep), truths={i: self.truths[i] for i in keep})


def plan_mapping(
    data: Measurements,
    options: MapOptions | None = None,
    truth: Mapping[str, Sequence[float]] | None = None,
    beacons: Sequence[str] | None = None,
    labels: Mapping[str, str] | None = None,
) -> MapPlan:
    """Check a mapping of ``data`` (the beacons ``beacons``, all if None) before any search.

    ``labels`` name the options in messages (e.g. ``{"backend": "--backend",
    "box": "--box"}``).  The backend is built once here (a sosbox method), so
    pool workers started afterwards fork from a process that has built it.

    Raises
    ------
    ConfigError, DataError
        For invalid options, a truth that does not fit, or a beacon with too
        few measurements (or positions that are not distinct) for its budget.
    """
    opts = options or MapOptions()
    _check_box(opts, data, (labels or {}).get("box"))
    check_names(opts.settings, labels)
    chosen = data.select(beacons)
    truths = match_truth(chosen, truth, selected=beacons is not None)
    if opts.method != "sosbox":  # options of the data's dimension (x0), not per beacon
        get_estimator(opts.method).check(opts.method_options, chosen.dim)
    else:
        make_backend(opts.model.template(chosen.dim), opts.settings)
    planned = tuple(plan_beacon(b, opts) for b in chosen.beacons)
    return MapPlan(data.source, data.dim, opts, replace(chosen, beacons=planned), truths)


def _check_box(options: MapOptions, data: Measurements, label: str | None) -> None:
    """Refuse a given box of another dimension than the measurements'."""
    if options.box is None or len(options.box[0]) == data.dim or label is None:
        return  # without a label, each beacon's search says it (naming the beacon)
    raise ConfigError(
        f"{label}: {2 * len(options.box[0])} numbers given but "
        f"{data.source} is {data.dim}D ({2 * data.dim} numbers needed)"
    )


#: Settings fields whose values are names looked up in the plugin registry.
_NAMED = {"backend": "backends", "split": "splits", "fallback_split": "splits"}


def check_names(settings: Settings, labels: Mapping[str, str] | None = None) -> None:
    """Raise ConfigError naming the option when a backend or split name is unknown."""
    registry = get_registry()
    for key, table in _NAMED.items():
        value = getattr(settings, key)
        if value is None:
            continue
        try:
            getattr(registry, table).get(value)
        except PluginError as exc:
            raise ConfigError(f"{(labels or {}).get(key, key)}: {exc}") from None
