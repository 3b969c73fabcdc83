"""Templates from coefficient tables (no sympy) against the sympy front end, and the generator."""

from __future__ import annotations

import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest
import sympy
from template_checks import assert_same_template, random_parameters

from sosbox import ConfigError, ConstraintFamily, SymbolicError, polynomial_family
from sosbox.core.polynomial import polynomial_template
from sosbox.symbolic.pregenerate import constraint_tables, template_module

x, y, z, s = sympy.symbols("x y z s")
a, b, c, px, py, r, e = sympy.symbols("a b c px py r e")

#: Families polynomial in their parameters: integer, dyadic and other rational
#: coefficients, cross terms, several constraints, products of three parameters.
FAMILIES = [
    ("range2d", (x, y), (px, py, r), [(r**2 - (x - px) ** 2 - (y - py) ** 2, "eq")]),
    ("bilinear", (x, y), (px, py, a), [((x - px) * (y - py) - a, "eq")]),
    (
        "general3d",
        (x, y, z),
        (a, b, c),
        [
            (
                a * x**2
                - 3 * b * x * y
                + sympy.Rational(5, 7) * y * z
                + c * z**2
                - a * b * x
                + 2 * y
                - c
                + 1,
                "ge",
            )
        ],
    ),
    (
        "scaled-offset",
        (x, y),
        (a, b),
        [((a * x - b) ** 2 - (y - a * b) ** 2 + x * y / 3, "ge"), (a * b * x - b**3 / 5, "ge")],
    ),
    (
        "three-factors",
        (x, s),
        (a, b, c, r, e),
        [((s * r + e) ** 2 - (x - a * b * c) ** 2, "ge"), (a * b * c * x * s - e**3 + r / 3, "ge")],
    ),
    ("linear", (x,), (a,), [(a * x + 1, "eq")]),
]


def _family(case: tuple) -> ConstraintFamily:  # type: ignore[type-arg]
    name, variables, parameters, constraints = case
    return ConstraintFamily(name, variables, parameters, constraints, description=f"{name} test")


def _from_tables(family: ConstraintFamily):  # type: ignore[no-untyped-def]
    return polynomial_family(
        family.name,
        tuple(map(str, family.variables)),
        tuple(map(str, family.parameters)),
        constraint_tables(family),
        description=family.description,
    )


@pytest.mark.parametrize("case", FAMILIES, ids=[f[0] for f in FAMILIES])
def test_tables_give_the_sympy_template(case: tuple) -> None:  # type: ignore[type-arg]
    family = _family(case)
    assert_same_template(_from_tables(family), family.template, np.random.default_rng(5))


@pytest.mark.parametrize("case", FAMILIES, ids=[f[0] for f in FAMILIES])
def test_the_generated_module_holds_the_tables(case: tuple) -> None:  # type: ignore[type-arg]
    family = _family(case)
    namespace: dict[str, object] = {}
    exec(compile(template_module([family], "Tables."), "generated", "exec"), namespace)
    tables = namespace["FAMILIES"][family.name]  # type: ignore[index]
    built = polynomial_family(family.name, description=family.description, **tables)
    assert_same_template(built, family.template, np.random.default_rng(6), n=300, n_exact=10)


def test_generated_source_is_deterministic_and_fits_the_line_length() -> None:
    families = [_family(case) for case in FAMILIES]
    text = template_module(families, "Tables of the test families.\n\nMore words.")
    assert text == template_module(families, "Tables of the test families.\n\nMore words.")
    assert all(len(line) <= 100 for line in text.splitlines())
    assert text.startswith('"""Tables of the test families.\n\nMore words.\n"""\n')
    assert "# 1 1: " in text  # each entry is labelled with its polynomial


def test_gram_abs_bounds_the_exact_term_sums() -> None:
    """``gram_abs`` is at least the exact sum of the terms' absolute values."""
    third, fifth = Fraction(1, 3), Fraction(-1, 5)
    entries = [
        [(third, (1, 0)), (fifth, (0, 1)), (1, (2, 0))],
        [("2/7", (1, 1))],
        [(-1, (0, 0)), (third, (0, 3))],
    ]
    template = polynomial_template("ge", entries, 2)
    rng = np.random.default_rng(8)
    theta = random_parameters(rng, 500, 2)
    A = template.gram_abs(theta)
    for k in range(500):
        t = [Fraction(float(v)) for v in theta[k]]
        exact_abs = [
            sum(abs(Fraction(coef)) * abs(t[0]) ** m[0] * abs(t[1]) ** m[1] for coef, m in e)
            for e in entries
        ]
        got = [A[k, 0, 0], A[k, 0, 1], A[k, 1, 1]]
        assert all(Fraction(float(g)) >= v for g, v in zip(got, exact_abs, strict=True))
    assert np.all(A[:, 0, 1] == A[:, 1, 0])
    assert template.rounding_ops == 2 + 3 + 2  # degree 2 + 3 terms + 2 (the sympy rule)
    unit = template.gram_abs(np.ones((1, 2)))[0]
    exact = [Fraction(23, 15), Fraction(2, 7), Fraction(4, 3)]  # the absolute coefficient sums
    assert all(
        Fraction(float(v)) >= w for v, w in zip(unit[[0, 0, 1], [0, 1, 1]], exact, strict=True)
    )
    assert np.all(unit[[0, 0, 1], [0, 1, 1]] <= np.array([23 / 15, 2 / 7, 4 / 3]) * (1 + 1e-14))


def test_rounding_ops_and_separability_follow_the_sympy_rules() -> None:
    zero: list[tuple[int, tuple[int, ...]]] = []
    entries = [[(-1, (0,))], zero, [(1, (1,))], [(-1, (0,))], zero, [(2, (2,)), (1, (0,))]]
    template = polynomial_template("eq", entries, 1)
    assert template.separable and template.rounding_ops == 2 + 2 + 2
    theta = np.array([[3.0], [-0.5]])
    F = template.gram(theta)
    np.testing.assert_array_equal(
        F[0], [[-1.0, 0.0, 3.0], [0.0, -1.0, 0.0], [3.0, 0.0, 2 * 9.0 + 1]]
    )
    assert template.exact_gram is not None
    assert template.exact_gram([Fraction(1, 2)])[2][2] == Fraction(3, 2)
    one = [(1, (0,))]
    assert polynomial_template("eq", [one, [(1, (1,))], one], 1).separable  # (x, 1) is linear
    crossed = polynomial_template("eq", [one, [(3, (1,))], zero, one, zero, one], 1)
    assert not crossed.separable  # an x y term


@pytest.mark.parametrize(
    ("kind", "entries", "p", "message"),
    [
        ("gt", [[], [], []], 1, "kind must be"),
        ("eq", [[], []], 1, "not the upper triangle"),
        ("eq", [[(1, (0,))]], 1, "not the upper triangle"),
        ("eq", [[("one", (0,))], [], []], 1, "not a rational"),
        ("eq", [[(1, (0, 1))], [], []], 1, "must be 1 integers"),
        ("eq", [[(1, (-1,))], [], []], 1, "must be 1 integers"),
    ],
)
def test_bad_tables_are_refused(kind: str, entries: list, p: int, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ConfigError, match=message):
        polynomial_template(kind, entries, p)  # type: ignore[arg-type]


def test_a_family_table_must_match_its_variables() -> None:
    with pytest.raises(ConfigError, match="does not match 2 variables"):
        polynomial_family("f", ("x", "y"), ("a",), [("eq", [[(1, (0,))], [], []])])
    with pytest.raises(ConfigError, match="constraint family 'f', constraint 0: kind"):
        polynomial_family("f", ("x",), ("a",), [("lt", [[(1, (0,))], [], []])])


def test_non_polynomial_families_are_refused() -> None:
    family = ConstraintFamily("sqrt", (x,), (a,), [(x**2 - sympy.sqrt(a), "eq")])
    with pytest.raises(SymbolicError, match="not polynomial in the parameters"):
        constraint_tables(family)
    twins = [_family(FAMILIES[0]), _family(FAMILIES[0])]
    with pytest.raises(SymbolicError, match="share a name"):
        template_module(twins, "Twins.")


def test_polynomial_templates_import_no_sympy() -> None:
    code = (
        "import sys\n"
        "from sosbox import polynomial_family\n"
        "t = polynomial_family('f', ('x',), ('a',), [('eq', [[(1, (0,))], [(1, (1,))], []])])\n"
        "t.constraints[0].gram([[2.0]])\n"
        "print('sympy' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
