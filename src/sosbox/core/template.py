"""Numeric Gram templates: what the engine and the backends know of a constraint.

A constraint ``f(x; theta) (= 0 | >= 0)`` quadratic in ``x in R^n`` has the Gram
form ``f = Q^T F(theta) Q`` with ``Q = (x_1, ..., x_n, 1)``.  A template turns an
``(N, p)`` array of measurement parameters into the ``(N, n+1, n+1)`` array of
``F(theta_k)`` in one call.  Templates are produced by :mod:`sosbox.symbolic`
(or by hand); this module holds only numbers and callables.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Literal

import numpy as np

from sosbox.core.box import FloatArray
from sosbox.core.normal_form import transform_abs
from sosbox.core.point_check import DEFAULT_TOLERANCE, PointCheck, as_point, constraint_names
from sosbox.errors import ConfigError, DataError

Kind = Literal["eq", "ge"]
ExactGram = Callable[[Sequence[Fraction]], list[list[Fraction]]]

__all__ = ["MAX_MAGNITUDE", "ExactGram", "FamilyTemplate", "GramTemplate", "Kind"]

#: Largest coefficient magnitude a search accepts: the coefficients of every
#: constraint in the box-normalised coordinates of the initial box (their
#: absolute terms, with parameters below one counted as one) must stay below
#: ``2^960`` (about 1e289), so that the verifier's rounding bounds, sums and
#: squares stay finite in double precision.
MAX_MAGNITUDE = 2.0**960


@dataclass(frozen=True)
class GramTemplate:
    """One quadratic constraint of a family, in numeric form.

    Attributes
    ----------
    kind
        ``"eq"`` for ``f = 0``, ``"ge"`` for ``f >= 0``.
    gram
        ``params (N, p) -> F (N, n+1, n+1)``, symmetric.
    gram_abs
        ``params (N, p) -> A (N, n+1, n+1)`` with ``|F_computed - F_exact| <=
        gamma(rounding_ops) * A`` entrywise: the sum of the absolute values of
        the terms of each entry.  Used for the rounding bound of verification.
    rounding_ops
        Floating-point operations behind one entry of ``gram`` (degree plus
        number of terms), for the ``gamma_k = k u / (1 - k u)`` bound.
    separable
        True when the quadratic part has no cross terms ``x_i x_j`` (``i != j``)
        for any parameter value: the closed-form backend then applies.
    exact_gram
        ``params -> F`` in rational arithmetic, or None when some entry is not a
        polynomial in the parameters (exact verification is then unavailable).
    """

    kind: Kind
    gram: Callable[[FloatArray], FloatArray]
    gram_abs: Callable[[FloatArray], FloatArray]
    rounding_ops: int
    separable: bool
    exact_gram: ExactGram | None = None


@dataclass(frozen=True)
class FamilyTemplate:
    """A constraint family: one or more constraints per measurement.

    A measurement is certified inconsistent with a box when *any* of its
    constraints is.  All constraints share the unknowns and the parameters.

    The compiled callables do not pickle; a template with a ``recipe`` (a
    picklable callable that builds it again, as sympy families and coefficient
    tables set) pickles as that recipe and is rebuilt when unpickled, so it
    reaches worker processes with the standard library's :mod:`pickle`.
    """

    name: str
    variables: tuple[str, ...]
    parameters: tuple[str, ...]
    constraints: tuple[GramTemplate, ...]
    description: str = ""
    recipe: Callable[[], FamilyTemplate] | None = field(default=None, repr=False, compare=False)

    def __reduce_ex__(self, protocol: Any) -> Any:
        """Pickle as :attr:`recipe` when there is one (the callables are closures)."""
        if self.recipe is None:
            return super().__reduce_ex__(protocol)
        return (_rebuild, (self.recipe,))

    def __post_init__(self) -> None:
        if not self.constraints:
            raise ConfigError(f"constraint family {self.name!r} has no constraints")

    @property
    def dim(self) -> int:
        """Number of unknowns ``n``."""
        return len(self.variables)

    @property
    def n_parameters(self) -> int:
        """Number of parameters per measurement ``p``."""
        return len(self.parameters)

    @property
    def separable(self) -> bool:
        """True when every constraint of the family is separable."""
        return all(c.separable for c in self.constraints)

    @property
    def exact_available(self) -> bool:
        """True when every constraint supports rational-arithmetic evaluation."""
        return all(c.exact_gram is not None for c in self.constraints)

    def check_parameters(self, parameters: FloatArray) -> FloatArray:
        """Return ``parameters`` as a finite ``(N, p)`` float array or raise ConfigError."""
        arr = np.asarray(parameters, dtype=np.float64)
        if arr.ndim == 1 and self.n_parameters == 1:
            arr = arr[:, None]
        if arr.ndim != 2 or arr.shape[1] != self.n_parameters:
            raise ConfigError(
                f"family {self.name!r} expects parameters of shape (N, {self.n_parameters}) "
                f"({', '.join(self.parameters)}), got {arr.shape}"
            )
        if arr.shape[0] == 0:
            raise ConfigError(f"family {self.name!r}: no measurements given")
        bad = ~np.isfinite(arr)
        if bad.any():
            row = int(np.argmax(bad.any(axis=1)))
            raise ConfigError(f"family {self.name!r}: measurement {row} has a non-finite parameter")
        return arr

    def check_point(
        self,
        unknowns: Any,
        parameters: Any,
        *,
        names: Sequence[str] | None = None,
        tolerance: float = DEFAULT_TOLERANCE,
    ) -> PointCheck:
        """Evaluate every constraint at a known point, for one or all measurement rows.

        ``f_ij = Q^T F_j(theta_i) Q`` with ``Q = (x, 1)``; see
        :class:`~sosbox.core.point_check.PointCheck` for when a value holds.

        Parameters
        ----------
        unknowns
            The point ``x``: ``n`` values in the order of :attr:`variables`, or a
            mapping from variable names to values.
        parameters
            ``(N, p)`` measurement rows, or one row of ``p`` values.
        names
            One name per constraint for the report (default ``"0"``, ``"1"``, ...).
        tolerance
            Relative tolerance ``tau >= 0`` on the terms' magnitude.

        Raises
        ------
        ConfigError
            For a point, parameters, names or tolerance of the wrong form.
        """
        point = as_point(unknowns, self.variables, self.name)
        rows = np.asarray(parameters, dtype=np.float64)
        if rows.ndim == 1 and self.n_parameters > 1:
            rows = rows[None, :]
        theta = self.check_parameters(rows)
        if not (np.isfinite(tolerance) and tolerance >= 0):
            raise ConfigError(f"family {self.name!r}: tolerance must be >= 0, got {tolerance!r}")
        q = np.append(point, 1.0)
        grams = [(c.gram(theta), c.gram_abs(theta)) for c in self.constraints]
        values = np.column_stack([np.einsum("i,nij,j->n", q, F, q) for F, _ in grams])
        magnitude = np.abs(q)
        scales = np.column_stack(
            [np.einsum("i,nij,j->n", magnitude, A, magnitude) for _, A in grams]
        )
        return PointCheck(
            family=self.name,
            variables=self.variables,
            point=tuple(float(v) for v in point),
            names=constraint_names(names, len(self.constraints), self.name),
            kinds=tuple(c.kind for c in self.constraints),
            values=values,
            scales=scales,
            tolerance=float(tolerance),
        )

    def check_scale(self, parameters: FloatArray, lo: FloatArray, hi: FloatArray) -> None:
        """Refuse data too large for double precision on the box ``[lo, hi]``.

        The bound is :data:`MAX_MAGNITUDE` on ``|T|^T A(max(1, |theta|)) |T|``,
        ``A`` the template's term magnitudes and ``T`` the box normalisation:
        it dominates every quantity the search and the verifier compute on the
        box or any sub-box.  Values whose squares overflow (a range of 1e155,
        an error bound of 1e308) fail it; there is no silent ``inf`` arithmetic.

        Raises
        ------
        DataError
            Naming the first measurement that is too large.
        """
        box_lo = np.broadcast_to(np.asarray(lo, dtype=np.float64), (1, self.dim))
        box_hi = np.broadcast_to(np.asarray(hi, dtype=np.float64), (1, self.dim))
        theta = np.maximum(1.0, np.abs(parameters))
        with np.errstate(over="ignore", invalid="ignore"):
            peak = np.zeros(theta.shape[0])
            for constraint in self.constraints:
                M = transform_abs(
                    constraint.gram_abs(theta),
                    np.repeat(box_lo, theta.shape[0], axis=0),
                    np.repeat(box_hi, theta.shape[0], axis=0),
                )
                peak = np.maximum(peak, np.where(np.isfinite(M), M, np.inf).max(axis=(1, 2)))
        too_large = ~(peak <= MAX_MAGNITUDE)
        if too_large.any():
            row = int(np.argmax(too_large))
            raise DataError(
                f"family {self.name!r}: measurement {row} is too large for double precision "
                f"on the initial box (a coefficient reaches {peak[row]:.3g}; the limit is "
                f"{MAX_MAGNITUDE:.3g}): rescale the data to smaller units"
            )


def _rebuild(recipe: Callable[[], FamilyTemplate]) -> FamilyTemplate:
    """Unpickle a :class:`FamilyTemplate`: build it with its recipe."""
    return recipe()
