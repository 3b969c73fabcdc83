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
from typing import Literal

import numpy as np

from sosbox.core.box import FloatArray
from sosbox.errors import ConfigError

Kind = Literal["eq", "ge"]
ExactGram = Callable[[Sequence[Fraction]], list[list[Fraction]]]

__all__ = ["ExactGram", "FamilyTemplate", "GramTemplate", "Kind"]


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
    label: str = ""


@dataclass(frozen=True)
class FamilyTemplate:
    """A constraint family: one or more constraints per measurement.

    A measurement is certified inconsistent with a box when *any* of its
    constraints is.  All constraints share the unknowns and the parameters.
    """

    name: str
    variables: tuple[str, ...]
    parameters: tuple[str, ...]
    constraints: tuple[GramTemplate, ...]
    description: str = ""
    metadata: dict[str, str] = field(default_factory=dict)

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
