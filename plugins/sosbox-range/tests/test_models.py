"""The range-model seam: models own their families, parameters, unknowns and boxes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pytest
import synthetic
from numpy.typing import NDArray

from sosbox.errors import ConfigError
from sosbox_range import BeaconData, MapOptions, map_beacon
from sosbox_range.bounds import default_box
from sosbox_range.families import FAMILY_NAMES, build_family, family_name, family_parameters
from sosbox_range.mapping import BeaconResult
from sosbox_range.models import BoundedError, ExactRange, RangeModel, Unknown
from sosbox_range.output import beacon_to_dict


def test_models_own_the_registered_families() -> None:
    assert FAMILY_NAMES == ("range2d", "range3d", "range2d-bounded", "range3d-bounded")
    assert ExactRange().family(3) == family_name(3, 0.0) == "range3d"
    assert BoundedError(0.5).family(2) == family_name(2, 0.5) == "range2d-bounded"
    assert ExactRange.template(2) is build_family("range2d")


@pytest.mark.parametrize("e", [0.0, 0.7])
def test_parameters_and_default_box_are_the_models(e: float) -> None:
    pos = synthetic.circle(12)
    r = synthetic.ranges(pos, np.array([1.0, 2.0]))
    model = BoundedError(e) if e else ExactRange()
    np.testing.assert_array_equal(model.parameters(pos, r), family_parameters(pos, r, e))
    lo, hi = model.default_box(pos, r, 2)
    expected = default_box(pos, r, 2, e)
    np.testing.assert_array_equal(lo, expected[0])
    np.testing.assert_array_equal(hi, expected[1])


def test_map_options_take_the_model_from_the_error_bound_or_as_given() -> None:
    assert MapOptions().model == ExactRange()
    assert MapOptions(error_bound=2.0).model == BoundedError(2.0)
    opts = MapOptions(model=BoundedError(1.5))
    assert opts.error_bound == 1.5 and opts.to_dict()["error_bound"] == 1.5
    with pytest.raises(ConfigError, match="contradicts"):
        MapOptions(error_bound=1.0, model=BoundedError(2.0))
    with pytest.raises(ConfigError, match="error_bound"):
        BoundedError(-1.0)


@dataclass(frozen=True)
class ScaledRange(RangeModel):
    """A model with an extra unknown: ranges measured with an unknown scale ``s``.

    ``s^2 r^2 - |x - p|^2 = 0``, ``s`` in [0.8, 1.2] (the seam's shape for the
    next model; a test family, not registered with sosbox).
    """

    name: ClassVar[str] = "scaled"
    extra_unknowns: ClassVar[tuple[Unknown, ...]] = (Unknown("s", (0.8, 1.2)),)

    @classmethod
    def family_for(cls, dim: int) -> str:
        return f"test-scaled{dim}d"

    @classmethod
    def describe(cls, dim: int) -> str:
        return "test: s^2 r^2 - |x - p|^2 = 0"

    @classmethod
    def declare(cls, dim: int) -> Any:
        import sympy

        from sosbox.plugin_api import ConstraintFamily

        x = sympy.symbols("x y z"[: 2 * dim - 1].split())
        p = sympy.symbols([f"p{a}" for a in "xyz"[:dim]])
        s, r = sympy.symbols("s r")
        d2 = sum((xi - pi) ** 2 for xi, pi in zip(x, p, strict=True))
        return ConstraintFamily(cls.family_for(dim), (*x, s), (*p, r), [(s**2 * r**2 - d2, "eq")])

    def parameters(self, positions: NDArray[np.float64], ranges: NDArray[np.float64]) -> Any:
        return np.column_stack([positions, ranges])

    def reach(self, ranges: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.nextafter(np.asarray(ranges) * 1.2, np.inf)


def test_a_model_with_an_extra_unknown_is_one_class() -> None:
    pos = synthetic.lawnmower(40)
    truth, scale = np.array([2.7, -1.9]), 1.1
    beacon = BeaconData("s", pos, synthetic.ranges(pos, truth) / scale)
    res = map_beacon(beacon, MapOptions.create(model=ScaledRange(), min_size=1e-3), truth=truth)
    assert isinstance(res, BeaconResult)
    assert res.family == "test-scaled2d" and res.status != "empty"
    assert res.initial_box is not None and len(res.initial_box[0]) == 2  # the position box
    assert res.box is not None and len(res.box[0]) == 2 and res.contains_truth
    lo, hi = res.extras["s"]
    assert lo <= scale <= hi and hi - lo < 0.1
    assert beacon_to_dict(res)["extras"] == {"s": [lo, hi]}
