"""``sosbox locate`` with the heading unknown: the epochs' boxes from the heading model.

The entry points for :func:`~sosbox_range.localization.locate.locate`:

* :func:`heading_model`: the heading model of a motion bound (odometry with
  heading changes), None when there is none;
* :func:`heading_boxes`: every epoch's :class:`HeadingBox
  <sosbox_range.localization.heading_search.HeadingBox>` (its box, its
  heading arc, its counts);
* :func:`as_epoch_box`: a heading box as the heading-free search's
  :class:`~sosbox_range.localization.epoch_search.EpochBox`, for the tube,
  the estimates and the JSON.

The boxes rest on the heading model's assumption
(:meth:`RelativeOdometry.describe
<sosbox_range.localization.relative_odometry.RelativeOdometry.describe>`)
instead of the heading-free motion bound's; the tube between epochs keeps
the heading-free bound (it holds whatever the heading did).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from sosbox_range.localization.epoch_search import EpochBox
from sosbox_range.localization.epochs import Anchor
from sosbox_range.localization.heading_search import HeadingBox, heading_epochs_of, heading_search
from sosbox_range.localization.motion import MotionBound, OdometryBound
from sosbox_range.localization.relative_odometry import RelativeOdometry

__all__ = ["as_epoch_box", "heading_boxes", "heading_model"]

FloatArray = NDArray[np.float64]


def heading_model(motion: MotionBound, **errors: float) -> RelativeOdometry | None:
    """The heading model of ``motion``: an :class:`OdometryBound` whose odometry has heading
    changes; None otherwise.  ``errors``: :class:`RelativeOdometry`'s ``per_metre``,
    ``floor``, ``turn_error``, ``drift`` (its defaults otherwise)."""
    if not isinstance(motion, OdometryBound) or motion.odometry.heading_change is None:
        return None
    return RelativeOdometry(motion, **errors)


def heading_boxes(
    times: FloatArray,
    beacon_ids: Sequence[str],
    ranges: FloatArray,
    anchors: Mapping[str, Anchor],
    model: RelativeOdometry,
    error_bound: float,
    window: float,
    at: FloatArray,
    scale: tuple[float, float] | None,
    min_size: float,
    auto_k: float | None,
    outlier_fraction: float = 0.0,
) -> list[HeadingBox]:
    """The box and heading arc of every epoch of ``at`` (the arguments of ``locate``'s options:
    the band ``E``, the window, the scale interval, ``settings.min_size``, ``auto_k`` and
    ``settings.outlier_fraction``)."""
    epochs = heading_epochs_of(
        times, beacon_ids, ranges, anchors, model, error_bound, window, at, scale
    )
    return [heading_search(e, min_size, auto_k, outlier_fraction) for e in epochs]


def as_epoch_box(box: HeadingBox) -> EpochBox:
    """``box`` without its heading fields."""
    return EpochBox(
        box.t,
        box.lo,
        box.hi,
        box.n_ranges,
        box.tolerated,
        box.c_hi,
        box.clusters,
        box.status,
        box.witness,
        box.cpu,
    )
