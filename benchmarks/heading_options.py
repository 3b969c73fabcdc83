"""The formulations of ``sosbox locate --heading`` measured against the one it uses.

Each function boxes one epoch (a
:class:`~sosbox_range.localization.heading_search.HeadingEpoch`, the budget
given) and returns ``(lo, hi, pairs)``: the hull of the surviving leaves
(None when none survive) and the (box, range) pair tests it made.  They are
measurement prototypes for ``benchmarks/bench_heading.py``, sound in the same
sense as the search they are compared with, not parts of the plugin:

* :func:`sectors` (option d): ``S`` heading sectors of width ``w``; in a sector
  the point ``R(theta) Delta`` lies within ``2 |Delta| sin(w / 4)`` of its value
  at the sector's middle, so each sector is a heading-free search of the
  engine (``range2d-bounded``, separable) with the beacons moved by ``-R(theta_m)
  Delta`` and that radius added to the bands; the box is the hull of the
  sectors' boxes;
* :func:`theta_boxes` (option c): a branch and prune over ``(x, y, theta)``
  boxes in numpy, each range tested as in a sector (the exact box distance to
  the moved beacon, the band widened by the sector's radius), splitting
  ``theta`` while ``max |Delta| x width`` exceeds the position box's side;
* :func:`pose_family` (option b): the engine's search over ``(x, y, c, s)``
  with the quadratic family ``|w (x, y) - b + R(c, s) Delta|`` in the band
  (``R(c, s) = [[c, -s], [s, c]]``), not separable, decided by a backend
  (``batched``, ``clarabel``); the circle ``c^2 + s^2 = 1`` is a row of the
  same family (``w = 0``, ``b = 0``, ``Delta = (1, 0)``, band ``[1, 1]``)
  repeated ``b + 1`` times, so that a box it is certified off cannot survive
  on the budget.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.plugin_api import ConstraintFamily, FamilyTemplate, LeafKind, Settings, search
from sosbox_range.localization.epoch_search import search_epoch
from sosbox_range.localization.epochs import Epoch
from sosbox_range.localization.heading_search import HeadingEpoch
from sosbox_range.mapping.budget import fraction_for
from sosbox_range.models.bounds import default_box
from sosbox_range.models.range_models import BoundedError

FloatArray = NDArray[np.float64]
Hull = tuple[FloatArray | None, FloatArray | None, int]


def _rotation(theta: float) -> FloatArray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _sector_radius(length: FloatArray, width: float | FloatArray) -> FloatArray:
    """``2 |Delta| sin(w / 4)``, rounded up (the chord to an arc's middle)."""
    return np.asarray(
        np.nextafter(2 * length * np.sin(np.asarray(width) / 4) * (1 + 1e-12), np.inf)
    )


def sectors(epoch: HeadingEpoch, tolerated: int, count: int, min_size: float) -> Hull:
    """Option (d): ``count`` sectors, each a heading-free search; the hull of their boxes."""
    width = 2 * math.pi / count
    length = np.hypot(epoch.offsets[:, 0], epoch.offsets[:, 1])
    slack = epoch.bands + _sector_radius(length, width)
    settings = Settings(min_size=min_size, outlier_fraction=fraction_for(tolerated, len(epoch)))
    model = BoundedError(1e-300)  # the whole band in the slack
    los, his, pairs = [], [], 0
    for k in range(count):
        moved = epoch.centres - epoch.offsets @ _rotation((k + 0.5) * width).T
        sector = Epoch(epoch.t, epoch.beacon_ids, moved, epoch.ranges, slack, epoch.times)
        box = search_epoch(sector, model, settings, None)
        pairs += box.n_ranges  # (the engine's own count is not exposed by search_epoch)
        if box.lo is not None and box.hi is not None:
            los.append(box.lo)
            his.append(box.hi)
    if not los:
        return None, None, pairs
    return np.min(los, axis=0), np.max(his, axis=0), pairs


def theta_boxes(
    epoch: HeadingEpoch, tolerated: int, min_size: float, max_boxes: int = 2_000_000
) -> Hull:
    """Option (c): branch and prune over ``(x, y, theta)`` with interval enclosures."""
    n = len(epoch)
    length = np.hypot(epoch.offsets[:, 0], epoch.offsets[:, 1])
    longest = float(length.max(initial=0.0))
    reach = np.nextafter(epoch.band_hi + length, np.inf) * (1 + 1e-15)
    lo, hi = default_box(epoch.centres, reach, tolerated)
    # boxes: x_lo, y_lo, x_hi, y_hi, t_lo, t_hi
    boxes = np.array([[lo[0], lo[1], hi[0], hi[1], 0.0, 2 * math.pi]])
    leaves: list[FloatArray] = []
    pairs = 0
    while boxes.shape[0]:
        pairs += boxes.shape[0] * n
        if pairs > max_boxes * n:
            leaves.append(boxes)
            break
        mid = (boxes[:, 4] + boxes[:, 5]) / 2
        w = boxes[:, 5] - boxes[:, 4]
        c, s = np.cos(mid), np.sin(mid)
        # the moved beacons b - R(theta_m) Delta per box and range, and the sector radius
        moved = epoch.centres[None] - np.stack(
            [c[:, None] * epoch.offsets[None, :, 0] - s[:, None] * epoch.offsets[None, :, 1],
             s[:, None] * epoch.offsets[None, :, 0] + c[:, None] * epoch.offsets[None, :, 1]],
            axis=2,
        )  # fmt: skip
        radius = _sector_radius(length[None, :], w[:, None])
        plo, phi = boxes[:, 0:2], boxes[:, 2:4]
        below = plo[:, None, :] - moved
        above = moved - phi[:, None, :]
        gap = np.maximum(np.maximum(below, above), 0.0)
        far = np.maximum(np.abs(below), np.abs(above))
        near = np.sqrt((gap * gap).sum(axis=2)) * (1 - 1e-15)
        farthest = np.sqrt((far * far).sum(axis=2)) * (1 + 1e-15)
        # a margin for the rotation's rounding (|moved| ~ |b|)
        margin = 1e-12 * (np.abs(epoch.centres).max() + longest + 1.0)
        ok = (near - radius - margin <= epoch.band_hi[None]) & (
            farthest + radius + margin >= epoch.band_lo[None]
        )
        alive = n - ok.sum(axis=1) <= tolerated
        boxes = boxes[alive]
        w = w[alive]
        side = np.maximum(boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1])
        size = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
        split_theta = longest * w > side
        done = (size <= min_size) & ~split_theta
        leaves.append(boxes[done])
        boxes, split_theta = boxes[~done], split_theta[~done]
        th, ps = boxes[split_theta], boxes[~split_theta]
        tm = (th[:, 4] + th[:, 5]) / 2
        a, b = th.copy(), th.copy()
        a[:, 5], b[:, 4] = tm, tm
        quads = []
        xm, ym = (ps[:, 0] + ps[:, 2]) / 2, (ps[:, 1] + ps[:, 3]) / 2
        for kx in (0, 1):
            for ky in (0, 1):
                q = ps.copy()
                q[:, 0 if kx else 2] = xm
                q[:, 1 if ky else 3] = ym
                quads.append(q)
        boxes = np.concatenate([a, b, *quads])
    out = np.concatenate(leaves) if leaves else np.zeros((0, 6))
    if out.shape[0] == 0:
        return None, None, pairs
    return out[:, 0:2].min(axis=0), out[:, 2:4].max(axis=0), pairs


@cache
def pose_template() -> FamilyTemplate:
    """The ``(x, y, c, s)`` family of option (b)."""
    import sympy

    x, y, c, s = sympy.symbols("x y c s")
    w, bx, by, dx, dy, r, e, r_lo = sympy.symbols("w bx by dx dy r e r_lo")
    z1 = w * x - bx + c * dx - s * dy
    z2 = w * y - by + s * dx + c * dy
    d2 = z1**2 + z2**2
    family = ConstraintFamily(
        "pose2d-bounded",
        (x, y, c, s),
        (w, bx, by, dx, dy, r, e, r_lo),
        [((r + e) ** 2 - d2, "ge"), (d2 - r_lo**2, "ge")],
        description="pose (x, y, cos, sin): r - e <= |w x - b + R Delta| <= r + e",
    )
    return family.template


def pose_parameters(epoch: HeadingEpoch, tolerated: int) -> FloatArray:
    """The rows of the ranges, then ``tolerated + 1`` rows of the circle."""
    rows = np.column_stack(
        [
            np.ones(len(epoch)),
            epoch.centres,
            epoch.offsets,
            epoch.ranges,
            epoch.bands,
            epoch.band_lo,
        ]
    )
    circle = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0], (tolerated + 1, 1))
    return np.concatenate([rows, circle])


def pose_family(
    epoch: HeadingEpoch,
    tolerated: int,
    min_size: float,
    backend: str,
    heading_width: float = 0.05,
    **extra: Any,
) -> tuple[FloatArray | None, FloatArray | None, dict[str, Any]]:
    """Option (b): the engine's search over ``(x, y, c, s)``; returns the hull and the counters."""
    params = pose_parameters(epoch, tolerated)
    length = np.hypot(epoch.offsets[:, 0], epoch.offsets[:, 1])
    reach = np.nextafter(epoch.band_hi + length, np.inf) * (1 + 1e-15)
    lo, hi = default_box(epoch.centres, reach, tolerated)
    box = (np.r_[lo, -1.0, -1.0], np.r_[hi, 1.0, 1.0])
    n = params.shape[0]
    settings = Settings(
        min_size=min_size,
        min_width=(None, None, heading_width, heading_width),
        outlier_fraction=fraction_for(tolerated, n),
        backend=backend,
        **extra,
    )
    result = search(pose_template(), params, box, settings=settings)
    alive = result.leaf_kinds != LeafKind.DEAD_END
    stats = {
        "solves": result.stats.solves,
        "tests": result.stats.tests,
        "boxes": result.stats.boxes_evaluated,
        "elapsed": result.elapsed,
        "stop": result.stop_reason,
    }
    if not np.any(alive):
        return None, None, stats
    return result.leaves_lo[alive, :2].min(axis=0), result.leaves_hi[alive, :2].max(axis=0), stats
