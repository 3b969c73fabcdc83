"""The scale interval's fold into the slack, and the mapped beacon's radius, by brute force."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sosbox_range.localization.anchors import anchors_from_file
from sosbox_range.localization.epochs import Anchor, _folded, epochs_of
from sosbox_range.localization.motion import SpeedBound

INTERVALS = [(0.8, 1.2), (0.93, 0.94), (0.934, 0.934), (1.0, 1.0), (0.5, 2.0), (1e-3, 1e3)]


@pytest.mark.parametrize(("lo", "hi"), INTERVALS)
def test_every_scale_of_the_interval_is_within_the_slack(lo: float, hi: float) -> None:
    rng = np.random.default_rng(int(lo * 1000) + int(hi))
    r = np.r_[rng.uniform(0, 200, 2000), rng.uniform(0, 1e6, 200), 0.0, 1e-300]
    scaled, slack = _folded(r, np.zeros_like(r), (lo, hi))
    for s in np.r_[lo, hi, rng.uniform(lo, hi, 200)]:
        d = s * r
        assert np.all(np.abs(scaled - d) <= slack), s
    if lo == hi:
        assert np.all(slack <= 8 * np.spacing(np.maximum(r * hi, 1.0)))  # only rounding


def test_the_fold_through_epochs_of_keeps_the_beacon_radius_and_the_motion() -> None:
    """An epoch holds ``c r`` with slack ``m + h + w r``: brute force over s in [lo, hi]."""
    rng = np.random.default_rng(11)
    t = np.sort(rng.uniform(0, 10, 300))
    ids = [str(b) for b in rng.choice(["p", "q"], t.size)]
    r = rng.uniform(1, 80, t.size)
    anchors = {"p": Anchor((0.0, 0.0)), "q": Anchor((5.0, 5.0), 0.75)}
    lo, hi = 0.9, 0.97
    epochs = epochs_of(t, ids, r, anchors, SpeedBound(0.5), 1.0, np.array([5.0]), (lo, hi))
    (epoch,) = epochs
    inside = np.abs(t - 5.0) <= 1.0
    assert len(epoch) == int(inside.sum())
    radius = np.where(np.array(ids)[inside] == "q", 0.75, 0.0)
    motion = 0.5 * np.abs(t[inside] - 5.0)
    np.testing.assert_allclose(epoch.ranges, r[inside] * (lo + hi) / 2, rtol=1e-15)
    assert np.all(epoch.slack >= motion + radius + r[inside] * (hi - lo) / 2)
    for s in rng.uniform(lo, hi, 300):
        assert np.all(np.abs(epoch.ranges - s * r[inside]) <= epoch.slack - motion - radius + 1e-12)


def test_epochs_of_without_a_scale_keeps_the_ranges() -> None:
    t = np.array([0.0, 1.0, 2.0])
    anchors = {"a": Anchor((1.0, 2.0))}
    (epoch,) = epochs_of(
        t, ["a"] * 3, np.array([3.0, 4.0, 5.0]), anchors, SpeedBound(2.0), 1.0, np.array([1.0])
    )
    np.testing.assert_array_equal(epoch.ranges, [3.0, 4.0, 5.0])
    np.testing.assert_array_equal(epoch.slack, [2.0, 0.0, 2.0])


def test_a_mapped_beacons_radius_covers_every_point_of_its_box(tmp_path: Path) -> None:
    rng = np.random.default_rng(12)
    doc = {
        "format": "sosbox-range-map",
        "beacons": [
            {"id": "a", "status": "ok", "box": {"lo": [1.0, -2.0], "hi": [3.5, -1.25]}},
            {"id": "b", "status": "ambiguous", "box": {"lo": [0, 0], "hi": [1, 1]},
             "hull": {"lo": [-4.0, 6.0], "hi": [-1.0, 9.0]}},
            {"id": "c", "status": "failed", "box": None},
        ],
    }  # fmt: skip
    path = tmp_path / "map.json"
    path.write_text(json.dumps(doc))
    anchors, left_out = anchors_from_file(path)
    assert left_out == ["c"] and sorted(anchors) == ["a", "b"]
    assert anchors["b"].centre == (-2.5, 7.5)  # the hull, not the best cluster's box
    for b, box in (("a", doc["beacons"][0]["box"]), ("b", doc["beacons"][1]["hull"])):
        lo, hi = np.array(box["lo"]), np.array(box["hi"])  # type: ignore[index]
        p = rng.uniform(lo, hi, (400, 2))
        p[:4] = [lo, hi, [lo[0], hi[1]], [hi[0], lo[1]]]  # the corners: the worst points
        x = rng.uniform(-60, 60, (400, 2))
        c, h = np.array(anchors[b].centre), anchors[b].radius
        gap = np.abs(
            np.linalg.norm(x[:, None] - p[None], axis=2) - np.linalg.norm(x - c, axis=1)[:, None]
        )
        assert np.all(gap <= h)
        assert h == pytest.approx(np.linalg.norm(hi - lo) / 2, rel=1e-9)
