"""What ``sosbox map`` takes from the data: the settings given as ``auto``.

``sosbox map RANGES --trajectory T --model scale --error-bound auto`` chooses
every setting the data can choose from each beacon's own data: the band, and
unless given, the leaf size (``--min-size auto``), the scale resolution
(``--scale-resolution auto``) and the outlier budget (``--outliers auto``);
it then tightens the box (``--no-tighten``: not) and fits a point inside it.
A setting given by a flag or the ``--config`` file is used as given.  The
exact model (``--error-bound 0``) has no band to choose a resolution from.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sosbox.plugin_api import float_flag

__all__ = ["AUTO", "DataChoices", "data_choices", "is_auto", "number_or_auto"]

AUTO = "auto"


def number_or_auto(text: str) -> float | str:
    """argparse ``type`` of a number flag that also takes ``auto``."""
    if text == AUTO:
        return AUTO
    try:
        return float_flag(text)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (a number or auto)") from None


def is_auto(value: Any) -> bool:
    """Whether ``value`` (a flag's or a file key's) asks for the data's choice."""
    return isinstance(value, str) and value == AUTO


@dataclass(frozen=True)
class DataChoices:
    """The settings the data choose in one run, and the defaults that follow from them.

    ``choose`` names the settings of :data:`~sosbox_range.mapping.choices.CHOOSABLE`
    chosen per beacon; ``auto_outliers`` is ``K`` of the tuned budget when
    ``--outliers`` was not given (None: as given); ``tighten`` and
    ``point_estimate`` are the search's last two steps.
    """

    choose: frozenset[str]
    auto_outliers: float | None
    tighten: bool
    point_estimate: bool


def data_choices(
    *,
    error_bounds: Sequence[Any],
    min_size: Any,
    scale_resolution: Any,
    scale_model: bool,
    outliers_given: bool,
    auto_k: float,
    tighten: bool | None,
) -> DataChoices:
    """The run's :class:`DataChoices` from the values given (None or empty: not given).

    ``error_bounds`` holds the file's and the flag's values in order (the
    last wins); ``auto`` chooses the band, and then also the resolution and
    the budget unless they are given, the tightening unless ``--no-tighten``,
    and the point estimate.  ``min_size`` or ``scale_resolution`` ``auto``
    chooses that one from a fixed band ``> 0``.
    """
    band = error_bounds[-1] if error_bounds else None
    chosen_band = is_auto(band)
    banded = chosen_band or (band is not None and float(band) > 0)
    choose = set()
    if chosen_band:
        choose.add("error_bound")
    if banded and (is_auto(min_size) or (chosen_band and min_size is None)):
        choose.add("min_size")
    if (
        banded
        and scale_model
        and (is_auto(scale_resolution) or (chosen_band and scale_resolution is None))
    ):
        choose.add("scale_resolution")
    return DataChoices(
        frozenset(choose),
        auto_k if chosen_band and not outliers_given else None,
        chosen_band if tighten is None else tighten,
        point_estimate=chosen_band,
    )
