"""The range-model seam: models own their families, parameters, unknowns and boxes."""

from __future__ import annotations

import numpy as np
import pytest
import synthetic

from sosbox.errors import ConfigError
from sosbox_range import MapOptions
from sosbox_range.models.bounds import default_box
from sosbox_range.models.families import FAMILY_NAMES, build_family, family_name, family_parameters
from sosbox_range.models.range_models import BoundedError, ExactRange, ScaledRange, Unknown


def test_models_own_the_registered_families() -> None:
    assert FAMILY_NAMES == (
        "range2d-scale",
        "range3d-scale",
        "range2d",
        "range3d",
        "range2d-bounded",
        "range3d-bounded",
    )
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


def test_a_model_with_an_extra_unknown_reports_it_apart_from_the_position() -> None:
    """The seam for extra unknowns (the scale model's ``s``; see test_scale_model.py)."""
    model = ScaledRange(0.0)
    assert model.extra_unknowns == (Unknown("s", (0.8, 1.2)),)
    assert ExactRange().extra_unknowns == () and ExactRange().split(((0, 1), (2, 3))) == (
        ((0, 1), (2, 3)),
        {},
    )
    lo, hi = model.with_unknowns([0.0, 1.0], [2.0, 3.0])
    np.testing.assert_array_equal(lo, [0.0, 1.0, 0.8])
    assert model.split(((*lo,), (*hi,))) == (((0.0, 1.0), (2.0, 3.0)), {"s": (0.8, 1.2)})
