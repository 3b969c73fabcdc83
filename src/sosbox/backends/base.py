"""The backend contract.

A backend receives ``(K, n+1, n+1)`` Gram matrices ``P`` of polynomials ``p`` in
box-normalised coordinates and answers, for each, whether it found multipliers
``sigma >= 0, eps > 0`` with ``P + diag(sigma, -eps - sum(sigma))`` positive
definite (see :mod:`sosbox.core.certificate`).  It never prunes anything itself:
the engine verifies every multiplier it returns before using it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from sosbox.core.box import FloatArray
from sosbox.core.decisions import Decisions
from sosbox.core.template import FamilyTemplate

__all__ = ["Backend", "BackendFactory", "BackendSpec"]


@runtime_checkable
class Backend(Protocol):
    """Decides batches of positivity problems."""

    name: str

    def decide(self, problems: FloatArray) -> Decisions:
        """Decide ``p_k > 0 on [-1, 1]^n`` for each Gram matrix ``problems[k]``."""
        ...


BackendFactory = Callable[[FamilyTemplate, Mapping[str, Any]], Backend]


@dataclass(frozen=True)
class BackendSpec:
    """A named backend factory (what the plugin hook registers).

    ``factory(family, options)`` builds a backend for one search; it raises
    :class:`~sosbox.errors.ConfigError` when the backend does not apply to the
    family (or an option is invalid) and :class:`~sosbox.errors.BackendError`
    when its solver is missing or broken.
    """

    name: str
    factory: BackendFactory
    description: str = ""
