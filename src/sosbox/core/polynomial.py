"""Gram templates of constraints polynomial in their parameters, from coefficient tables.

No sympy here: a constraint whose Gram entries ``F_ij(theta)`` are polynomials
with rational coefficients in the measurement parameters is given by those
coefficients, one :data:`Entry` (a tuple of ``(coefficient, exponents)``
terms) per entry of the upper triangle, row by row.  Such tables are derived
once by sympy (:func:`sosbox.symbolic.pregenerate.template_module` writes them
into a Python module a plugin commits) and turned into a
:class:`~sosbox.core.template.GramTemplate` here in microseconds, so a family
built from them needs no sympy at run time.

Evaluation and rounding
-----------------------
An entry is evaluated term by term, in the order given, and summed left to
right.  A term of degree ``d`` is the coefficient times ``d`` parameter
factors (repeated multiplications; a coefficient ``1`` or ``-1`` costs
nothing), so one entry takes at most ``d + T`` rounded operations for ``T``
terms, the coefficient's own rounding included.  Every template gets the
rounding count of the sympy front end, ``max(degree + T + 2)`` over its
entries, which covers this.

``gram_abs`` sums the terms' absolute values the same way and then rounds the
sum up by the factor ``1 + 4 k u`` (``k = rounding_ops``, ``u = 2^-53``):
the result is at least the exact term sum and at least that sum computed in
any order with up to ``k`` rounded operations (gradual underflow aside, which
the verifier bounds separately), hence never below what a template compiled
by sympy from the same polynomials gives.

``exact_gram`` evaluates the polynomials in rational arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from fractions import Fraction
from functools import partial
from typing import TypeAlias

import numpy as np

from sosbox.core.box import FloatArray
from sosbox.core.template import ExactGram, FamilyTemplate, GramTemplate, Kind
from sosbox.errors import ConfigError

__all__ = [
    "ConstraintTable",
    "Entry",
    "ExactTerms",
    "Term",
    "exact_gram_of",
    "polynomial_family",
    "polynomial_template",
]

#: A coefficient: a Fraction, an int, or a fraction string such as ``"-3/2"``.
Coefficient: TypeAlias = Fraction | int | str
#: One term: the coefficient and the exponent of each parameter.
Term: TypeAlias = tuple[Coefficient, Sequence[int]]
#: One Gram entry: its terms, summed in this order (none: the entry is zero).
Entry: TypeAlias = Sequence[Term]
#: One constraint: its kind and its entries (upper triangle, row by row).
ConstraintTable: TypeAlias = tuple[Kind, Sequence[Entry]]
#: Entries as exact terms, the form :func:`exact_gram_of` evaluates.
ExactTerms: TypeAlias = Sequence[Sequence[tuple[Fraction, tuple[int, ...]]]]

_KINDS = ("eq", "ge")
_UNIT_ROUNDOFF = 2.0**-53


def _size(n_entries: int, where: str) -> int:
    """``m`` with ``m (m + 1) / 2 = n_entries`` (``m >= 2``), or ConfigError."""
    m = (math.isqrt(8 * n_entries + 1) - 1) // 2
    if m < 2 or m * (m + 1) // 2 != n_entries:
        raise ConfigError(
            f"{where}: {n_entries} entries is not the upper triangle of an "
            "(n+1) x (n+1) Gram matrix with n >= 1"
        )
    return m


def _terms(entry: Entry, n_parameters: int, where: str) -> list[tuple[Fraction, tuple[int, ...]]]:
    """The checked terms of one entry, zero coefficients left out."""
    out = []
    for coefficient, exponents in entry:
        try:
            c = Fraction(coefficient)
        except (TypeError, ValueError, ZeroDivisionError):
            raise ConfigError(f"{where}: coefficient {coefficient!r} is not a rational") from None
        powers = tuple(exponents)
        if len(powers) != n_parameters or not all(
            isinstance(p, int) and not isinstance(p, bool) and p >= 0 for p in powers
        ):
            raise ConfigError(f"{where}: exponents {powers!r} must be {n_parameters} integers >= 0")
        if c != 0:
            out.append((c, powers))
    return out


def exact_gram_of(entries: ExactTerms, size: int) -> ExactGram:
    """``theta -> F`` in rational arithmetic from the exact terms of the upper triangle."""
    upper = [(i, j) for i in range(size) for j in range(i, size)]
    tables = [list(terms) for terms in entries]

    def exact_gram(theta: Sequence[Fraction]) -> list[list[Fraction]]:
        out = [[Fraction(0)] * size for _ in range(size)]
        for (i, j), terms in zip(upper, tables, strict=True):
            total = Fraction(0)
            for coefficient, monomial in terms:
                value = coefficient
                for t, power in zip(theta, monomial, strict=True):
                    if power:
                        value *= t**power
                total += value
            out[i][j] = out[j][i] = total
        return out

    return exact_gram


def _factors(monomial: tuple[int, ...]) -> list[int]:
    """The parameter index of each factor of a monomial, in parameter order."""
    return [k for k, power in enumerate(monomial) for _ in range(power)]


def _entry_evaluator(
    terms: list[tuple[Fraction, tuple[int, ...]]], absolute: bool
) -> Callable[[FloatArray], FloatArray | float]:
    """``columns (p, N) -> (N,)`` values of one entry (a float when it is constant)."""
    program = [
        (abs(float(c)) if absolute else float(c), _factors(monomial)) for c, monomial in terms
    ]

    def evaluate(columns: FloatArray) -> FloatArray | float:
        total: FloatArray | float = 0.0
        for k, (c, factors) in enumerate(program):
            if not factors:
                value: FloatArray | float = c
            else:
                value = columns[factors[0]]
                for f in factors[1:]:
                    value = value * columns[f]
                if c == -1.0:
                    value = -value
                elif c != 1.0:
                    value = c * value
            total = value if k == 0 else total + value
        return total

    return evaluate


def _gram_evaluator(
    entries: list[Callable[[FloatArray], FloatArray | float]],
    size: int,
    n_parameters: int,
    absolute: bool,
    scale: float = 1.0,
) -> Callable[[FloatArray], FloatArray]:
    """``params (N, p) -> (N, size, size)``, symmetric, from per-entry evaluators."""
    rows = np.array([i for i in range(size) for _ in range(i, size)])
    cols = np.array([j for i in range(size) for j in range(i, size)])

    def gram(theta: FloatArray) -> FloatArray:
        theta = np.asarray(theta, dtype=np.float64)
        if theta.ndim != 2 or theta.shape[1] != n_parameters:
            raise ConfigError(
                f"expected parameters of shape (N, {n_parameters}), got {theta.shape}"
            )
        columns = np.abs(theta.T) if absolute else theta.T
        flat = np.empty((len(entries), theta.shape[0]))
        for k, entry in enumerate(entries):
            flat[k] = entry(columns)
        if scale != 1.0:
            flat *= scale
        out = np.empty((theta.shape[0], size, size))
        out[:, rows, cols] = flat.T
        out[:, cols, rows] = flat.T
        return out

    return gram


def polynomial_template(kind: Kind, entries: Sequence[Entry], n_parameters: int) -> GramTemplate:
    """A :class:`GramTemplate` from the polynomial entries of its Gram matrix.

    Parameters
    ----------
    kind
        ``"eq"`` or ``"ge"``.
    entries
        The upper triangle of ``F(theta)`` row by row (``m (m + 1) / 2`` entries
        for ``m = n + 1``), each a sequence of ``(coefficient, exponents)`` terms.
    n_parameters
        Number of parameters ``p`` (the length of every exponent tuple).

    Raises
    ------
    ConfigError
        For a kind other than ``eq``/``ge``, a number of entries that is not a
        triangle, a coefficient that is not rational or exponents of the wrong length.
    """
    if kind not in _KINDS:
        raise ConfigError(f"kind must be 'eq' or 'ge', got {kind!r}")
    m = _size(len(entries), "polynomial template")
    exact = [_terms(e, n_parameters, f"entry {k}") for k, e in enumerate(entries)]
    rounding_ops = max(
        max((sum(monomial) for _, monomial in terms), default=0) + max(len(terms), 1) + 2
        for terms in exact
    )
    upper = [(i, j) for i in range(m) for j in range(i, m)]
    cross_terms = [t for (i, j), t in zip(upper, exact, strict=True) if i != j and j < m - 1]
    inflation = 1.0 + 4 * rounding_ops * _UNIT_ROUNDOFF
    return GramTemplate(
        kind=kind,
        gram=_gram_evaluator([_entry_evaluator(t, False) for t in exact], m, n_parameters, False),
        gram_abs=_gram_evaluator(
            [_entry_evaluator(t, True) for t in exact], m, n_parameters, True, inflation
        ),
        rounding_ops=rounding_ops,
        separable=not any(cross_terms),
        exact_gram=exact_gram_of(exact, m),
    )


def polynomial_family(
    name: str,
    variables: Sequence[str],
    parameters: Sequence[str],
    constraints: Sequence[ConstraintTable],
    description: str = "",
) -> FamilyTemplate:
    """A :class:`FamilyTemplate` from the coefficient tables of its constraints.

    Each constraint's Gram matrix must be ``(n+1) x (n+1)`` for the ``n``
    ``variables``; exponents follow the order of ``parameters``.
    """
    templates = []
    for k, (kind, entries) in enumerate(constraints):
        where = f"constraint family {name!r}, constraint {k}"
        if _size(len(entries), where) != len(variables) + 1:
            raise ConfigError(f"{where}: its Gram matrix does not match {len(variables)} variables")
        try:
            templates.append(polynomial_template(kind, entries, len(parameters)))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return FamilyTemplate(
        name=name,
        variables=tuple(variables),
        parameters=tuple(parameters),
        constraints=tuple(templates),
        description=description,
        recipe=partial(
            polynomial_family,
            name,
            tuple(variables),
            tuple(parameters),
            tuple(constraints),
            description,
        ),
    )
