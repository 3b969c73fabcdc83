"""Derive Gram templates of quadratic constraints with sympy, once per family.

For ``f(x; theta)`` quadratic in ``x = (x_1, ..., x_n)`` write
``f = x^T A(theta) x + b(theta)^T x + c(theta)``; its Gram matrix in the basis
``Q = (x_1, ..., x_n, 1)`` is::

    F(theta) = [[A,       b / 2],
                [b^T / 2, c    ]],   A_jj = [x_j^2] f,  A_ij = [x_i x_j] f / 2.

Each entry is a sympy expression in the parameters; it is compiled once with
:func:`sympy.lambdify` so that one numpy call evaluates ``F`` for N measurements.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache, partial
from typing import Any

import numpy as np
import sympy

from sosbox.core.box import FloatArray
from sosbox.core.point_check import DEFAULT_TOLERANCE, PointCheck
from sosbox.core.polynomial import ExactTerms, exact_gram_of
from sosbox.core.template import ExactGram, FamilyTemplate, GramTemplate, Kind
from sosbox.errors import SymbolicError

__all__ = ["ConstraintFamily", "QuadraticConstraint", "gram_matrix"]

_KINDS: tuple[Kind, ...] = ("eq", "ge")


def _symbols(names: Sequence[Any], what: str, family: str) -> tuple[sympy.Symbol, ...]:
    syms = tuple(sympy.Symbol(s) if isinstance(s, str) else s for s in names)
    for s in syms:
        if not isinstance(s, sympy.Symbol):
            raise SymbolicError(f"{family}: {what} must be sympy symbols or names, got {s!r}")
    if len(set(syms)) != len(syms):
        raise SymbolicError(f"{family}: repeated symbol among the {what}")
    return syms


def gram_matrix(
    expr: sympy.Expr,
    variables: Sequence[sympy.Symbol],
    parameters: Sequence[sympy.Symbol],
    family: str,
) -> sympy.Matrix:
    """The symbolic Gram matrix of ``expr`` in the basis ``(variables, 1)``.

    Raises
    ------
    SymbolicError
        If ``expr`` uses an undeclared symbol or a term that is not a
        polynomial of degree <= 2 in ``variables`` (the message names the term).
    """
    expr = sympy.sympify(expr)
    declared = set(variables) | set(parameters)
    expanded = sympy.expand(expr)
    terms = sympy.Add.make_args(expanded)
    for term in terms:
        stray = sorted(str(s) for s in term.free_symbols - declared)
        if stray:
            raise SymbolicError(
                f"{family}: symbol {stray[0]!r} in term {term} "
                "is neither a variable nor a parameter"
            )
    for term in terms:
        if not term.is_polynomial(*variables):
            raise SymbolicError(f"{family}: term {term} is not polynomial in the variables")
        if term.free_symbols & set(variables) and sympy.Poly(term, *variables).total_degree() > 2:
            raise SymbolicError(f"{family}: term {term} has degree > 2 in the variables")
    n = len(variables)
    poly = sympy.Poly(expanded, *variables)
    G = sympy.zeros(n + 1, n + 1)
    for monom, coeff in poly.terms():
        idx = [j for j, e in enumerate(monom) for _ in range(e)]
        if len(idx) == 0:
            G[n, n] += coeff
        elif len(idx) == 1:
            G[idx[0], n] += coeff / 2
            G[n, idx[0]] += coeff / 2
        elif idx[0] == idx[1]:
            G[idx[0], idx[0]] += coeff
        else:
            G[idx[0], idx[1]] += coeff / 2
            G[idx[1], idx[0]] += coeff / 2
    return G.applyfunc(sympy.expand)


def _exact_terms(
    entries: list[sympy.Expr], parameters: Sequence[sympy.Symbol]
) -> ExactTerms | None:
    """The exact ``(coefficient, exponents)`` terms of polynomial entries, or None if one is not."""
    compiled: list[list[tuple[Fraction, tuple[int, ...]]]] = []
    for e in entries:
        if not parameters:
            if not e.is_Rational:
                return None
            compiled.append([(Fraction(int(e.p), int(e.q)), ())])
            continue
        if not e.is_polynomial(*parameters):
            return None
        poly = sympy.Poly(e, *parameters)
        terms = []
        for monom, coeff in poly.terms():
            if not coeff.is_Rational:
                return None
            terms.append((Fraction(int(coeff.p), int(coeff.q)), tuple(int(m) for m in monom)))
        compiled.append(terms)
    return compiled


def _rounding_ops(entry: sympy.Expr, parameters: Sequence[sympy.Symbol]) -> int:
    terms = sympy.Add.make_args(entry)
    if parameters and entry.is_polynomial(*parameters):
        degree = sympy.Poly(entry, *parameters).total_degree() if entry.free_symbols else 0
        return int(degree) + len(terms) + 2
    return 4 * int(sympy.count_ops(entry)) + len(terms) + 8


def compile_template(
    G: sympy.Matrix, parameters: Sequence[sympy.Symbol], kind: Kind
) -> GramTemplate:
    """Compile a symbolic Gram matrix into a vectorised :class:`GramTemplate`."""
    m = G.shape[0]
    n = m - 1
    upper = [(i, j) for i in range(m) for j in range(i, m)]
    entries = [G[i, j] for i, j in upper]
    abs_entries = [sympy.Add(*(sympy.Abs(t) for t in sympy.Add.make_args(e))) for e in entries]
    value_fn = sympy.lambdify(list(parameters), entries, modules="numpy", cse=True)
    abs_fn = sympy.lambdify(list(parameters), abs_entries, modules="numpy", cse=True)
    rows = np.array([i for i, _ in upper])
    cols = np.array([j for _, j in upper])
    p = len(parameters)

    def assemble(fn: Callable[..., list[Any]]) -> Callable[[FloatArray], FloatArray]:
        def evaluate(theta: FloatArray) -> FloatArray:
            theta = np.asarray(theta, dtype=np.float64)
            N = theta.shape[0]
            values = fn(*(theta[:, k] for k in range(p)))
            flat = np.empty((len(upper), N))
            for k, v in enumerate(values):
                flat[k] = v
            out = np.empty((N, m, m))
            out[:, rows, cols] = flat.T
            out[:, cols, rows] = flat.T
            return out

        return evaluate

    exact_terms = _exact_terms(entries, parameters)
    exact_gram: ExactGram | None = None if exact_terms is None else exact_gram_of(exact_terms, m)
    separable = all(sympy.simplify(G[i, j]) == 0 for i in range(n) for j in range(n) if i != j)
    return GramTemplate(
        kind=kind,
        gram=assemble(value_fn),
        gram_abs=assemble(abs_fn),
        rounding_ops=max(_rounding_ops(e, parameters) for e in entries),
        separable=separable,
        exact_gram=exact_gram,
    )


@dataclass(frozen=True)
class _Component:
    expr: sympy.Expr
    kind: Kind
    gram: sympy.Matrix


class ConstraintFamily:
    """A family of quadratic constraints sharing unknowns and measurement parameters.

    Each measurement (one row of parameters) contributes every constraint of
    the family; it is certified inconsistent with a box when any of them is.

    Parameters
    ----------
    name
        Registry name of the family.
    variables
        The unknowns ``x_1, ..., x_n`` (sympy symbols or names).
    parameters
        The measurement parameters ``theta_1, ..., theta_p``.
    constraints
        ``(expr, kind)`` pairs with ``kind`` ``"eq"`` (``expr = 0``) or ``"ge"``
        (``expr >= 0``); each ``expr`` must be quadratic in the variables.
    description
        One line shown by ``sosbox plugins``.

    A family pickles with the standard library as its declaration (name,
    symbols, expressions); unpickling derives it again, once per process for
    equal declarations.  So does its :attr:`template` on its own.
    """

    def __init__(
        self,
        name: str,
        variables: Sequence[Any],
        parameters: Sequence[Any],
        constraints: Sequence[tuple[Any, str]],
        description: str = "",
    ) -> None:
        if not variables:
            raise SymbolicError(f"{name}: at least one variable is needed")
        self.name = name
        self.variables = _symbols(variables, "variables", name)
        self.parameters = _symbols(parameters, "parameters", name)
        overlap = set(self.variables) & set(self.parameters)
        if overlap:
            raise SymbolicError(
                f"{name}: {sorted(map(str, overlap))[0]!r} is both a variable and a parameter"
            )
        self.description = description
        components = []
        for expr, kind in constraints:
            if kind not in _KINDS:
                raise SymbolicError(f"{name}: kind must be 'eq' or 'ge', got {kind!r}")
            sym = sympy.sympify(expr)
            components.append(
                _Component(sym, kind, gram_matrix(sym, self.variables, self.parameters, name))
            )
        if not components:
            raise SymbolicError(f"{name}: no constraints given")
        self._components = tuple(components)
        self._template = FamilyTemplate(
            name=name,
            variables=tuple(map(str, self.variables)),
            parameters=tuple(map(str, self.parameters)),
            constraints=tuple(
                compile_template(c.gram, self.parameters, c.kind) for c in self._components
            ),
            description=description,
            recipe=partial(_template_of, *self._declaration()),
        )

    def _declaration(self) -> tuple[Any, ...]:
        """What defines the family: name, symbols, ``(expr, kind)`` pairs, description."""
        pairs = tuple((c.expr, c.kind) for c in self._components)
        return self.name, self.variables, self.parameters, pairs, self.description

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle as the declaration; :func:`_family_of` derives the family again."""
        return (_family_of, (type(self), *self._declaration()))

    @property
    def template(self) -> FamilyTemplate:
        """The numeric template the engine and the backends use."""
        return self._template

    @property
    def separable(self) -> bool:
        """True when no constraint has a cross term between unknowns."""
        return self._template.separable

    @property
    def expressions(self) -> tuple[sympy.Expr, ...]:
        """The constraint expressions."""
        return tuple(c.expr for c in self._components)

    @property
    def gram_matrices(self) -> tuple[sympy.Matrix, ...]:
        """Symbolic Gram matrices, one per constraint."""
        return tuple(c.gram for c in self._components)

    @property
    def dim(self) -> int:
        """Number of unknowns."""
        return len(self.variables)

    def gram(self, parameters: FloatArray, index: int = 0) -> FloatArray:
        """Evaluate constraint ``index``'s Gram matrices for ``(N, p)`` parameters."""
        return self._template.constraints[index].gram(self._template.check_parameters(parameters))

    def check_point(
        self,
        unknowns: Any,
        parameters: Any,
        *,
        names: Sequence[str] | None = None,
        tolerance: float = DEFAULT_TOLERANCE,
    ) -> PointCheck:
        """Every constraint at a known point: :meth:`FamilyTemplate.check_point`.

        ``unknowns`` may also map the variables' symbols to values.
        """
        return self._template.check_point(unknowns, parameters, names=names, tolerance=tolerance)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.name!r}, "
            f"variables={self.variables}, parameters={self.parameters})"
        )


class QuadraticConstraint(ConstraintFamily):
    """A family of one quadratic constraint ``expr = 0`` or ``expr >= 0``.

    Examples
    --------
    >>> x, y, px, py, r = sympy.symbols("x y px py r")
    >>> c = QuadraticConstraint("range2d", variables=(x, y), parameters=(px, py, r),
    ...                         expr=r**2 - (x - px)**2 - (y - py)**2, kind="eq")
    >>> c.gram(np.array([[1.0, 2.0, 3.0]])).shape
    (1, 3, 3)
    >>> c.separable
    True
    """

    def __init__(
        self,
        name: str,
        variables: Sequence[Any],
        parameters: Sequence[Any],
        expr: Any,
        kind: str = "eq",
        description: str = "",
    ) -> None:
        super().__init__(name, variables, parameters, [(expr, kind)], description=description)

    @property
    def expr(self) -> sympy.Expr:
        """The constraint expression."""
        return self.expressions[0]

    @property
    def kind(self) -> str:
        """``"eq"`` or ``"ge"``."""
        return self._template.constraints[0].kind


@lru_cache(maxsize=64)
def _declared(
    name: str,
    variables: tuple[sympy.Symbol, ...],
    parameters: tuple[sympy.Symbol, ...],
    constraints: tuple[tuple[sympy.Expr, str], ...],
    description: str,
) -> ConstraintFamily:
    """The family of a declaration, derived once per process."""
    return ConstraintFamily(name, variables, parameters, constraints, description)


def _template_of(*declaration: Any) -> FamilyTemplate:
    """Unpickle a family's template: the template of its declaration."""
    return _declared(*declaration).template


def _family_of(cls: type[ConstraintFamily], *declaration: Any) -> ConstraintFamily:
    """Unpickle a family as an instance of ``cls`` sharing the derived declaration's state."""
    family = cls.__new__(cls)
    family.__dict__.update(_declared(*declaration).__dict__)
    return family
