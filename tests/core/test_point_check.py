"""``check_point``: a family's constraints at a known point, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import sympy

import sosbox
from sosbox.core.template import FamilyTemplate, GramTemplate
from sosbox.errors import ConfigError
from sosbox.plugin_api import PointCheck


def _disc_and_line() -> FamilyTemplate:
    """By hand, no sympy: ``t0 - x^2 - y^2 >= 0`` and ``x + y - t1 = 0``."""

    def disc(theta: np.ndarray) -> np.ndarray:
        F = np.zeros((theta.shape[0], 3, 3))
        F[:, 0, 0] = F[:, 1, 1] = -1.0
        F[:, 2, 2] = theta[:, 0]
        return F

    def disc_abs(theta: np.ndarray) -> np.ndarray:
        return np.abs(disc(theta))

    def line(theta: np.ndarray) -> np.ndarray:
        F = np.zeros((theta.shape[0], 3, 3))
        F[:, 0, 2] = F[:, 2, 0] = F[:, 1, 2] = F[:, 2, 1] = 0.5
        F[:, 2, 2] = -theta[:, 1]
        return F

    def line_abs(theta: np.ndarray) -> np.ndarray:
        return np.abs(line(theta))

    return FamilyTemplate(
        "disc-line",
        ("x", "y"),
        ("t0", "t1"),
        (GramTemplate("ge", disc, disc_abs, 4, True), GramTemplate("eq", line, line_abs, 4, True)),
    )


def test_a_hand_written_family_gives_its_closed_form_values() -> None:
    theta = np.array([[25.0, 7.0], [4.0, 7.0], [30.0, 6.5]])
    check = _disc_and_line().check_point([3.0, 4.0], theta, names=("disc", "line"))
    # x^2 + y^2 = 25, x + y = 7 at (3, 4)
    np.testing.assert_array_equal(check.values, [[0.0, 0.0], [-21.0, 0.0], [5.0, 0.5]])
    np.testing.assert_array_equal(check.holds, [[True, True], [False, True], [True, False]])
    np.testing.assert_array_equal(check.violation, [[0, 0], [21, 0], [0, 0.5]])
    assert check.violated == ((1, 0), (2, 1)) and check.rows_violated == (1, 2)
    assert not check.ok and check.kinds == ("ge", "eq") and check.point == (3.0, 4.0)
    # the scale is the terms' magnitude at the point: x^2 + y^2 + t0, |x| + |y| + |t1|
    np.testing.assert_array_equal(check.scales[:, 0], [50.0, 29.0, 55.0])
    np.testing.assert_array_equal(check.scales[:, 1], [14.0, 14.0, 13.5])


def test_one_row_a_mapping_and_the_default_names() -> None:
    family = _disc_and_line()
    one = family.check_point({"y": 4.0, "x": 3.0}, [25.0, 7.0])
    assert one.values.shape == (1, 2) and one.ok and one.names == ("0", "1")


def test_rounding_holds_a_clear_miss_does_not() -> None:
    family = _disc_and_line()
    x = np.array([0.1, 0.2])
    rounded = family.check_point(x, [1.0, 0.3])  # 0.1 + 0.2 is 0.30000000000000004
    assert rounded.ok and rounded.values[0, 1] != 0.0
    assert not family.check_point(x, [1.0, 0.3 + 1e-6]).ok
    assert family.check_point(x, [1.0, 0.3 + 1e-6], tolerance=1e-3).ok


X, Y, PX, PY, C, S, K = sympy.symbols("x y px py c s k")
ALONG = C * (X - PX) + S * (Y - PY)  # distance along the measured bearing
DIST2 = (X - PX) ** 2 + (Y - PY) ** 2


def _cone(sign: int) -> sosbox.ConstraintFamily:
    """The bearing cone ``(u . d)^2 >= k^2 |d|^2`` and ``u . d >= 0``; ``sign=-1``: backwards."""
    cone = sign * (ALONG**2 - K**2 * DIST2)
    return sosbox.ConstraintFamily(
        "cone2d", (X, Y), (PX, PY, C, S, K), [(cone, "ge"), (ALONG, "ge")]
    )


def _bearings(truth: np.ndarray) -> np.ndarray:
    robots = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 9.0], [-3.0, 6.0]])
    seen = np.arctan2(*(truth - robots).T[::-1]) + np.radians([2.0, -1.0, 3.0, 0.0])
    half_angle = np.full(4, np.cos(np.radians(5.0)))
    return np.column_stack([robots, np.cos(seen), np.sin(seen), half_angle])


def test_a_bearing_cone_at_its_truth_matches_the_closed_form() -> None:
    truth = np.array([4.3, 2.6])
    theta = _bearings(truth)
    check = _cone(+1).check_point(truth, theta, names=("cone", "front"))
    d = truth - theta[:, :2]
    along = np.sum(theta[:, 2:4] * d, axis=1)
    expected = np.column_stack([along**2 - theta[:, 4] ** 2 * np.sum(d**2, axis=1), along])
    np.testing.assert_allclose(check.values, expected, rtol=1e-12)
    assert check.ok and (expected[:, 0] > 0).all()


def test_the_cone_with_its_signs_backwards_is_violated_on_every_row() -> None:
    truth = np.array([4.3, 2.6])
    theta = _bearings(truth)
    right = _cone(+1).check_point(truth, theta)
    wrong = _cone(-1).check_point({X: truth[0], Y: truth[1]}, theta, names=("cone", "front"))
    assert not wrong.ok
    assert wrong.violated == ((0, 0), (1, 0), (2, 0), (3, 0))
    np.testing.assert_allclose(wrong.violation[:, 0], right.values[:, 0], rtol=1e-12)
    report = str(wrong)
    assert report.startswith("cone2d at x=4.3, y=2.6, 4 measurement rows: 4 of 8 constraint")
    assert "\n0    cone        ge    -0.161   NO\n0    front       ge    5.022    yes" in report
    assert repr(wrong) == "PointCheck('cone2d', 4 rows x 2 constraints, 4 violated)"


def test_quadratic_constraint_checks_through_its_template() -> None:
    r = sympy.Symbol("r")
    family = sosbox.QuadraticConstraint("range2d", (X, Y), (PX, PY, r), r**2 - DIST2)
    theta = np.array([[0.0, 0.0, 5.0], [1.0, 1.0, 2.0]])
    check = family.check_point([3.0, 4.0], theta)
    np.testing.assert_allclose(check.values[:, 0], [0.0, 4.0 - 13.0], atol=1e-12)
    assert check.violated == ((1, 0),) and isinstance(check, PointCheck)


def test_the_report_lists_violated_rows_first_and_says_what_it_leaves_out() -> None:
    family = _disc_and_line()
    theta = np.column_stack([np.full(30, 25.0), np.full(30, 7.0)])
    theta[[4, 17], 0] = 1.0
    report = family.check_point([3.0, 4.0], theta).table(max_rows=1)
    lines = report.splitlines()
    assert "2 of 60 constraint values violated, on 2 rows; worst: row 4, constraint 0" in lines[0]
    assert [line.split()[0] for line in lines[2:4]] == ["4", "4"]
    assert lines[-2:] == [
        "... 1 more violated rows (table(None) lists them)",
        "(rows where every constraint holds are not listed)",
    ]
    everything = family.check_point([3.0, 4.0], theta[:3]).table(None)
    assert everything.splitlines()[0].endswith("3 measurement rows: every constraint holds")
    assert len(everything.splitlines()) == 2 + 3 * 2


@pytest.mark.parametrize(
    ("point", "parameters", "kwargs", "message"),
    [
        ([3.0], [25.0, 7.0], {}, "needs 2 values"),
        ({"x": 3.0}, [25.0, 7.0], {}, "no value for 'y'"),
        ({"x": 3.0, "y": 4.0, "z": 0.0}, [25.0, 7.0], {}, "unknown name 'z'"),
        ([3.0, np.nan], [25.0, 7.0], {}, "non-finite"),
        (["a", "b"], [25.0, 7.0], {}, "not numbers"),
        ([3.0, 4.0], [25.0], {}, r"shape \(N, 2\)"),
        ([3.0, 4.0], [25.0, np.inf], {}, "non-finite parameter"),
        ([3.0, 4.0], [25.0, 7.0], {"names": ("one",)}, "2 non-empty strings"),
        ([3.0, 4.0], [25.0, 7.0], {"tolerance": -1.0}, "tolerance must be >= 0"),
    ],
)
def test_bad_input_is_a_config_error(
    point: object, parameters: object, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        _disc_and_line().check_point(point, parameters, **kwargs)  # type: ignore[arg-type]
