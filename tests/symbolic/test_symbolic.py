"""Symbolic front end: Gram templates, refusals, separability."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import sympy
from numpy.typing import NDArray
from suite_support import range_family

from sosbox import ConfigError, ConstraintFamily, QuadraticConstraint, SymbolicError

FloatArray = NDArray[np.float64]

x, y, z = sympy.symbols("x y z")
a, b, c, px, py, r = sympy.symbols("a b c px py r")

# (name, variables, parameters, expression): quadratic in the variables, arbitrary in parameters.
CASES = [
    ("range2d", (x, y), (px, py, r), r**2 - (x - px) ** 2 - (y - py) ** 2),
    ("bilinear", (x, y), (px, py, a), (x - px) * (y - py) - a),
    (
        "general3d",
        (x, y, z),
        (a, b, c),
        a * x**2
        - 3 * b * x * y
        + sympy.Rational(5, 7) * y * z
        + c * z**2
        - a * b * x
        + 2 * y
        - c
        + 1,
    ),
    ("scaled-offset", (x, y), (a, b), (a * x - b) ** 2 - (y - a * b) ** 2 + x * y / 3),
    ("linear", (x,), (a,), a * x + 1),
    ("nonpolynomial-params", (x, y), (a, b), sympy.sqrt(a**2 + 1) * x * y - sympy.exp(b) * y**2),
]


def _evaluate(
    expr: sympy.Expr,
    variables: tuple[sympy.Symbol, ...],
    params: tuple[sympy.Symbol, ...],
    X: FloatArray,
    theta: FloatArray,
) -> FloatArray:
    fn = sympy.lambdify([*variables, *params], expr, modules="numpy")
    cols = [X[:, k] for k in range(X.shape[1])] + [theta[:, k] for k in range(theta.shape[1])]
    return np.asarray(np.broadcast_to(fn(*cols), (X.shape[0],)), dtype=np.float64)


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_gram_template_reproduces_the_expression(case: tuple) -> None:  # type: ignore[type-arg]
    name, variables, params, expr = case
    family = QuadraticConstraint(name, variables, params, expr)
    rng = np.random.default_rng(3)
    K = 200
    theta = rng.uniform(-3.0, 3.0, (K, len(params)))
    X = rng.uniform(-5.0, 5.0, (K, len(variables)))
    F = family.gram(theta)
    n = len(variables)
    assert F.shape == (K, n + 1, n + 1)
    assert np.array_equal(F, np.transpose(F, (0, 2, 1)))
    Q = np.column_stack([X, np.ones(K)])
    quad = np.einsum("ki,kij,kj->k", Q, F, Q)
    expected = _evaluate(expr, variables, params, X, theta)
    assert np.allclose(quad, expected, rtol=1e-12, atol=1e-10)
    # gram_abs bounds every entry's magnitude.
    constraint = family.template.constraints[0]
    assert np.all(np.abs(F) <= constraint.gram_abs(theta) * (1 + 1e-12))
    assert constraint.rounding_ops >= 1


@pytest.mark.parametrize("case", CASES[:5], ids=[c[0] for c in CASES[:5]])
def test_exact_gram_matches_float_gram(case: tuple) -> None:  # type: ignore[type-arg]
    name, variables, params, expr = case
    family = QuadraticConstraint(name, variables, params, expr)
    constraint = family.template.constraints[0]
    assert constraint.exact_gram is not None and family.template.exact_available
    rng = np.random.default_rng(5)
    for theta in rng.uniform(-3.0, 3.0, (10, len(params))):
        exact = constraint.exact_gram([Fraction(float(t)) for t in theta])
        F = family.gram(theta[None])[0]
        assert np.allclose(np.array(exact, dtype=float), F, rtol=1e-14, atol=1e-14)
        # And against sympy's own substitution, exactly.
        subs = {p: sympy.Rational(Fraction(float(t))) for p, t in zip(params, theta, strict=True)}
        G = family.gram_matrices[0].subs(subs)
        assert [[Fraction(int(v.p), int(v.q)) for v in G.row(i)] for i in range(G.rows)] == exact


def test_non_polynomial_parameters_have_no_exact_gram() -> None:
    _, variables, params, expr = CASES[-1]
    family = QuadraticConstraint("np", variables, params, expr)
    assert family.template.constraints[0].exact_gram is None
    assert not family.template.exact_available


def test_range_gram_matrix_by_hand(range2d: QuadraticConstraint) -> None:
    p0, p1, rr = range2d.parameters
    expected = sympy.Matrix([[-1, 0, p0], [0, -1, p1], [p0, p1, rr**2 - p0**2 - p1**2]])
    assert sympy.simplify(range2d.gram_matrices[0] - expected) == sympy.zeros(3, 3)
    assert range2d.dim == 2 and range2d.kind == "eq"


@pytest.mark.parametrize(
    ("expr", "fragment"),
    [
        (x**3 + y, "x**3"),
        (x * y * z, "x*y*z"),
        (x**2 * y - 1, "x**2*y"),
        (sympy.sin(x) + y, "sin(x)"),
        (1 / x + y, "1/x"),
        (sympy.sqrt(x) + y, "sqrt(x)"),
        (a * x**4, "x**4"),
    ],
)
def test_non_quadratic_terms_are_refused_and_named(expr: sympy.Expr, fragment: str) -> None:
    with pytest.raises(SymbolicError) as info:
        QuadraticConstraint("bad", (x, y, z), (a,), expr)
    message = str(info.value)
    assert fragment in message and "bad" in message


def test_unknown_symbol_is_refused_and_named() -> None:
    w = sympy.Symbol("w")
    with pytest.raises(SymbolicError, match="'w'"):
        QuadraticConstraint("stray", (x, y), (a,), x**2 + w * y - a)
    with pytest.raises(SymbolicError, match="'q'"):
        QuadraticConstraint("stray", ("x",), ("a",), "x**2 - q")


def test_other_malformed_families_are_refused() -> None:
    with pytest.raises(SymbolicError, match="kind"):
        QuadraticConstraint("k", (x,), (a,), x - a, kind="le")
    with pytest.raises(SymbolicError, match="both a variable and a parameter"):
        QuadraticConstraint("o", (x, a), (a,), x - a)
    with pytest.raises(SymbolicError, match="repeated"):
        QuadraticConstraint("rep", (x, x), (a,), x - a)
    with pytest.raises(SymbolicError, match="variable"):
        QuadraticConstraint("none", (), (a,), a)
    with pytest.raises(SymbolicError, match="no constraints"):
        ConstraintFamily("empty", (x,), (a,), [])


def test_separability_detection(range3d: QuadraticConstraint) -> None:
    assert range_family(2).separable and range3d.separable
    assert range3d.template.separable
    assert not QuadraticConstraint("b", (x, y), (px, py, a), (x - px) * (y - py) - a).separable
    # A cross term whose coefficient is a parameter is not separable (for some values).
    assert not QuadraticConstraint("ax", (x, y), (a,), x**2 + a * x * y).separable
    # A cross term that cancels after expansion is no cross term.
    assert QuadraticConstraint("c", (x, y), (a,), x * y - y * x + a * x**2).separable
    # A parameter-dependent square coefficient and linear terms keep separability.
    assert QuadraticConstraint("s", (x, y), (a, b), a * x**2 - b * y**2 + a * b * x).separable
    mixed = ConstraintFamily("mixed", (x, y), (a,), [(x**2 + y**2 - a, "eq"), (x * y - a, "ge")])
    assert [c.separable for c in mixed.template.constraints] == [True, False]
    assert not mixed.separable and not mixed.template.separable
    assert [c.kind for c in mixed.template.constraints] == ["eq", "ge"]


def test_check_parameters_shapes_and_values(range2d: QuadraticConstraint) -> None:
    template = range2d.template
    assert template.check_parameters(np.ones((4, 3))).shape == (4, 3)
    with pytest.raises(ConfigError, match=r"\(N, 3\)"):
        template.check_parameters(np.ones((4, 2)))
    with pytest.raises(ConfigError, match="no measurements"):
        template.check_parameters(np.ones((0, 3)))
    bad = np.ones((3, 3))
    bad[2, 1] = np.nan
    with pytest.raises(ConfigError, match="measurement 2"):
        template.check_parameters(bad)
    one = QuadraticConstraint("one", (x,), (a,), x**2 - a).template
    assert one.check_parameters(np.array([1.0, 2.0])).shape == (2, 1)
