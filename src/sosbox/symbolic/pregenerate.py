"""Pre-generated templates: the coefficient tables of a family, written once as Python source.

A family polynomial in its parameters need not pay for sympy at every start.
:func:`template_module` derives the Gram coefficient tables of
:class:`~sosbox.symbolic.quadratic.ConstraintFamily` declarations (the same
sympy derivation as :attr:`ConstraintFamily.template`) and writes them as a
Python module of plain data, which a plugin commits; at run time
:func:`~sosbox.core.polynomial.polynomial_family` builds each numeric
template from that data with numpy alone.  The plugin keeps its sympy
declarations as the definition and tests the committed tables against them
(sosbox-range does, in ``tests/test_generated_families.py``).

The terms of each entry are listed in sympy's printing order, the order in
which :func:`sympy.lambdify` sums them, so the numeric values match those of
the sympy template.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from fractions import Fraction

import sympy

from sosbox.core.polynomial import ConstraintTable, Entry
from sosbox.core.template import Kind
from sosbox.errors import SymbolicError
from sosbox.symbolic.quadratic import ConstraintFamily

__all__ = ["constraint_tables", "template_module"]

#: Longest line written (the project's line length).
LINE_LENGTH = 100


def _term(
    term: sympy.Expr, parameters: Sequence[sympy.Symbol], family: str
) -> tuple[int | str, tuple[int, ...]]:
    """``(coefficient, exponents)`` of one term; the coefficient an int or a fraction string."""
    if parameters:
        if not term.is_polynomial(*parameters):
            raise SymbolicError(f"{family}: term {term} is not polynomial in the parameters")
        ((monomial, coefficient),) = sympy.Poly(term, *parameters).terms()
    else:
        monomial, coefficient = (), term
    if not coefficient.is_Rational:
        raise SymbolicError(f"{family}: term {term} has a coefficient that is not rational")
    value = Fraction(int(coefficient.p), int(coefficient.q))
    return (int(value) if value.denominator == 1 else str(value)), tuple(int(e) for e in monomial)


def constraint_tables(family: ConstraintFamily) -> tuple[ConstraintTable, ...]:
    """The coefficient tables of ``family``: per constraint, its kind and entries.

    Entries are the upper triangle of each Gram matrix, row by row; each is
    its terms in sympy's printing order, as ``(coefficient, exponents)``.

    Raises
    ------
    SymbolicError
        If an entry is not a polynomial with rational coefficients in the parameters.
    """
    tables: list[ConstraintTable] = []
    for G, constraint in zip(family.gram_matrices, family.template.constraints, strict=True):
        m = G.shape[0]
        entries = []
        for i in range(m):
            for j in range(i, m):
                entry = sympy.expand(G[i, j])
                terms = [] if entry == 0 else entry.as_ordered_terms()
                entries.append(tuple(_term(t, family.parameters, family.name) for t in terms))
        kind: Kind = constraint.kind
        tables.append((kind, tuple(entries)))
    return tuple(tables)


def _literal(value: object) -> str:
    """``value`` (ints, strings, tuples of them) as source, strings in double quotes."""
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, tuple):
        items = [_literal(v) for v in value]
        return f"({items[0]},)" if len(items) == 1 else f"({', '.join(items)})"
    if isinstance(value, int) and not isinstance(value, bool):
        return repr(value)
    raise TypeError(f"no literal for {value!r}")


def _fits(indent: int, text: str) -> bool:
    return indent + len(text) <= LINE_LENGTH


def _entry_lines(entry: Entry, indent: int) -> list[str]:
    """One entry as source lines: one line if it fits, else one term per line."""
    pad = " " * indent
    text = _literal(tuple(entry))
    if _fits(indent, text + ","):
        return [f"{pad}{text},"]
    return [f"{pad}(", *(f"{pad}    {_literal(term)}," for term in entry), f"{pad}),"]


def _label(family: ConstraintFamily, G: sympy.Matrix, i: int, j: int, indent: int) -> str:
    """A comment naming the entry (its row and column in the basis) and its polynomial."""
    basis = [*map(str, family.variables), "1"]
    text = f"# {basis[i]} {basis[j]}: {sympy.expand(G[i, j])}"
    return " " * indent + (text if _fits(indent, text) else f"# {basis[i]} {basis[j]}")


def template_module(families: Sequence[ConstraintFamily], docstring: str) -> str:
    """Python source of a module whose ``FAMILIES`` holds the tables of ``families``.

    ``FAMILIES[name]`` is a dict with ``variables``, ``parameters`` and
    ``constraints``: the keyword arguments of
    :func:`~sosbox.core.polynomial.polynomial_family` besides the name and the
    description.  A comment before each entry shows its polynomial.  The
    source is deterministic and laid out as ``ruff format`` leaves it; the
    ``docstring`` (the module's, without quotes) must fit the line length.

    Raises
    ------
    SymbolicError
        If a family is not polynomial in its parameters, or two share a name.
    """
    names = [f.name for f in families]
    if len(set(names)) != len(names):
        raise SymbolicError("template_module: two families share a name")
    text = docstring.strip()
    lines = [
        f'"""{text}\n"""' if "\n" in text else f'"""{text}"""',
        "",
        "from typing import Any",
        "",
        '__all__ = ["FAMILIES"]',
        "",
        "FAMILIES: dict[str, dict[str, Any]] = {",
    ]
    for family in families:
        lines += [
            f"    {_literal(family.name)}: {{",
            f'        "variables": {_literal(tuple(map(str, family.variables)))},',
            f'        "parameters": {_literal(tuple(map(str, family.parameters)))},',
            '        "constraints": (',
        ]
        for G, (kind, entries) in zip(family.gram_matrices, constraint_tables(family), strict=True):
            lines += ["            (", f"                {_literal(kind)},", "                ("]
            upper = [(i, j) for i in range(G.shape[0]) for j in range(i, G.shape[0])]
            for (i, j), entry in zip(upper, entries, strict=True):
                lines.append(_label(family, G, i, j, 20))
                lines += _entry_lines(entry, 20) if entry else [" " * 20 + "(),"]
            lines += ["                ),", "            ),"]
        lines += ["        ),", "    },"]
    lines.append("}")
    return "\n".join(lines) + "\n"
