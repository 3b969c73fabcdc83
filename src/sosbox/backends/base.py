"""The backend contract.

A backend receives ``(K, n+1, n+1)`` Gram matrices ``P`` of polynomials ``p`` in
box-normalised coordinates and answers, for each, whether it found multipliers
``sigma >= 0, eps > 0`` with ``P + diag(sigma, -eps - sum(sigma))`` positive
definite (see :mod:`sosbox.core.certificate`).  It never prunes anything itself:
the engine checks every answer (:func:`~sosbox.core.decisions.checked_decisions`)
and verifies every multiplier it returns before using it.  An exception from
``decide`` stops the search with a :class:`~sosbox.errors.BackendError` or
leaves the batch undecided (setting ``on_backend_error``).  With a
``time_budget``, ``decide`` runs in a worker thread (one per search, not the
one that built the backend) and is abandoned at the deadline.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from sosbox.core.box import FloatArray
from sosbox.core.decisions import Decisions
from sosbox.core.template import FamilyTemplate
from sosbox.errors import BackendError

__all__ = ["Backend", "BackendFactory", "BackendSpec", "backend_failure", "backend_label"]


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


def backend_label(backend: object) -> str:
    """``backend 'name'`` for messages (the class name when ``name`` is no string)."""
    name = getattr(backend, "name", None)
    if not isinstance(name, str) or not name:
        name = type(backend).__name__
    return f"backend {name!r}"


def backend_failure(who: str, exc: Exception) -> BackendError:
    """One-line error for an exception a backend's ``decide`` raised.

    A :class:`~sosbox.errors.BackendError` that already names a backend
    (``backend '...``) is kept; anything else is wrapped with ``who`` and the
    exception's type.
    """
    if isinstance(exc, BackendError) and str(exc).startswith("backend '"):
        return exc
    detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return BackendError(f"{who} failed: {detail}")
