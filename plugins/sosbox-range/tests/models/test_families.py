"""The constraint families: Gram matrices against closed forms, registration, laziness."""

from __future__ import annotations

import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest

import sosbox
from sosbox.plugins.manager import get_registry
from sosbox_range.models.families import FAMILY_NAMES, build_family, family_name, family_parameters
from sosbox_range.models.range_models import ScaledRange


def quad_form(F: np.ndarray, x: np.ndarray) -> float:
    q = np.append(x, 1.0)
    return float(q @ F @ q)


@pytest.mark.parametrize("dim", [2, 3])
def test_equality_gram_evaluates_r2_minus_squared_distance(dim: int) -> None:
    rng = np.random.default_rng(dim)
    pos, x = rng.normal(size=(5, dim)) * 10, rng.normal(size=dim) * 10
    r = rng.uniform(0, 20, 5)
    fam = build_family(family_name(dim, 0.0))
    F = fam.constraints[0].gram(family_parameters(pos, r, 0.0))
    for k in range(5):
        expected = r[k] ** 2 - np.sum((x - pos[k]) ** 2)
        assert quad_form(F[k], x) == pytest.approx(expected, rel=1e-12, abs=1e-9)
    assert fam.constraints[0].kind == "eq" and fam.separable and fam.exact_available


@pytest.mark.parametrize("dim", [2, 3])
def test_bounded_family_is_the_annulus(dim: int) -> None:
    rng = np.random.default_rng(10 + dim)
    pos, x = rng.normal(size=(6, dim)) * 5, rng.normal(size=dim) * 5
    r = np.array([0.5, 1.0, 3.0, 7.0, 9.0, 12.0])
    e = 2.0
    fam = build_family(family_name(dim, e))
    theta = family_parameters(pos, r, e)
    np.testing.assert_allclose(theta[:, -1], np.maximum(r - e, 0.0))  # clamped lower radius
    outer, inner = (c.gram(theta) for c in fam.constraints)
    for k in range(6):
        d2 = np.sum((x - pos[k]) ** 2)
        assert quad_form(outer[k], x) == pytest.approx((r[k] + e) ** 2 - d2, abs=1e-9)
        assert quad_form(inner[k], x) == pytest.approx(d2 - max(r[k] - e, 0) ** 2, abs=1e-9)
    assert [c.kind for c in fam.constraints] == ["ge", "ge"] and fam.separable


@pytest.mark.parametrize("dim", [2, 3])
def test_check_point_gives_the_band_s_closed_form(dim: int) -> None:
    """At a beacon: ``(r + e)^2 - d^2``, ``d^2 - r_lo^2``, violated where ``|d - r| > e``."""
    rng = np.random.default_rng(20 + dim)
    pos, x = rng.normal(size=(40, dim)) * 10, rng.normal(size=dim) * 10
    d = np.linalg.norm(x - pos, axis=1)
    r = np.maximum(d + rng.uniform(-3.0, 3.0, 40), 0.0)
    e = 2.0
    check = build_family(family_name(dim, e)).check_point(x, family_parameters(pos, r, e))
    expected = np.column_stack([(r + e) ** 2 - d**2, d**2 - np.maximum(r - e, 0.0) ** 2])
    np.testing.assert_allclose(check.values, expected, rtol=1e-9, atol=1e-9)
    assert set(check.rows_violated) == set(np.flatnonzero(np.abs(d - r) > e + 1e-9))
    assert check.rows_violated and check.kinds == ("ge", "ge")


def test_check_point_of_the_scale_family_at_the_true_scale() -> None:
    """``(s r + e)^2 - d^2`` and ``d^2 - (a s - b)^2``: all hold for ranges read ``1 / s`` long."""
    rng = np.random.default_rng(7)
    pos, x, s = rng.normal(size=(30, 2)) * 10, np.array([3.0, -4.0]), 0.934
    d = np.linalg.norm(x - pos, axis=1)
    r = (d + rng.uniform(-0.9, 0.9, 30)) / s
    model = ScaledRange(1.0, (0.8, 1.2))
    theta = model.parameters(pos, r)
    check = build_family(model.family(2)).check_point({"x": 3.0, "y": -4.0, "s": s}, theta)
    a, b = theta[:, 4], theta[:, 5]
    expected = np.column_stack([(s * r + 1.0) ** 2 - d**2, d**2 - (a * s - b) ** 2])
    np.testing.assert_allclose(check.values, expected, rtol=1e-9, atol=1e-9)
    assert check.ok
    assert not build_family(model.family(2)).check_point([3.0, -4.0, 1.1], theta).ok


def test_families_are_cached_per_process() -> None:
    assert build_family("range2d") is build_family("range2d")


def test_registered_through_the_entry_point() -> None:
    reg = get_registry()
    for name in FAMILY_NAMES:
        assert "sosbox-range" in reg.families.origins[name]
        assert reg.families.get(name).build() is build_family(name)
    assert "sosbox-range" in reg.commands.origins["map"]


def test_hooks_import_nothing_heavy() -> None:
    code = (
        "import sys; import sosbox_range.hooks as h; h.sosbox_constraint_families(); "
        "h.sosbox_cli_commands(); "
        "print(sorted(m for m in ('sympy', 'matplotlib', 'tqdm') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_lower_radius_is_rounded_down_so_no_allowed_point_is_pruned() -> None:
    """r = 5 + 16 ulp/2, e = 2^-51: the exact r - e lies between two floats.

    Rounded to nearest, ``r_lo`` would be ``r`` itself and exclude the distances
    in ``[r - e, r)`` that the model allows.  The box below holds such points
    (its largest distance is about ``r - 2^-53``), so exact verification
    must not prune it.
    """
    r, e = 5.0 + 16 * 2.0**-51, 2.0**-51
    params = family_parameters(np.zeros((1, 2)), np.array([r]), e)
    r_lo = float(params[0, 4])
    assert Fraction(r_lo) <= Fraction(r) - Fraction(e) < Fraction(float(np.nextafter(r_lo, np.inf)))
    x = 5.0 + 14 * 2.0**-51
    box = ([x - 2.0**-50, 0.0], [x, 8e-8])
    far = Fraction(x) ** 2 + Fraction(8e-8) ** 2
    assert (Fraction(r) - Fraction(e)) ** 2 < far < Fraction(r) ** 2  # an allowed point inside
    kept = sosbox.search("range2d-bounded", params, box, verify="exact", min_size=1.0)
    assert kept.n_leaves == 1
    assert r - e == r  # rounded to nearest, r_lo would have been r itself


def test_lower_radius_is_the_largest_float_below_r_minus_e() -> None:
    rng = np.random.default_rng(11)
    r = rng.uniform(0.0, 10.0, 2_000) * 10.0 ** rng.uniform(-6, 6, 2_000)
    e = rng.uniform(0.0, 10.0, 2_000) * 10.0 ** rng.uniform(-6, 6, 2_000)
    for r_k, e_k in zip(r, e, strict=True):
        r_lo = float(family_parameters(np.zeros((1, 2)), np.array([r_k]), float(e_k))[0, 4])
        exact = max(Fraction(r_k) - Fraction(e_k), Fraction(0))
        assert Fraction(r_lo) <= exact < Fraction(float(np.nextafter(r_lo, np.inf)))
