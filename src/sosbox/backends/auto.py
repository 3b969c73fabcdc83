"""The default backend: closed form where it is exact, batched interior points otherwise.

Separable families are decided by the closed form (:mod:`sosbox.backends.separable`);
every other family by :mod:`sosbox.backends.batched`, whose undecided problems
(near-ties, rare) go to a fallback SDP solver, Clarabel by default.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sosbox.backends.base import Backend, BackendFactory
from sosbox.backends.batched import make_batched
from sosbox.backends.clarabel_backend import make_clarabel
from sosbox.backends.cvxpy_backend import make_cvxpy
from sosbox.backends.scs_backend import make_scs
from sosbox.backends.separable import make_separable
from sosbox.core.template import FamilyTemplate
from sosbox.errors import ConfigError

__all__ = ["FALLBACKS", "make_auto"]

#: Solver backends ``auto`` can send undecided problems to (option ``fallback``).
FALLBACKS: dict[str, BackendFactory] = {
    "clarabel": make_clarabel,
    "scs": make_scs,
    "cvxpy": make_cvxpy,
}


def _resolve(name: str) -> BackendFactory:
    try:
        return FALLBACKS[name]
    except KeyError:
        raise ConfigError(
            f"backend 'auto': unknown fallback {name!r}; choose one of "
            f"{', '.join(sorted(FALLBACKS))} or 'none'"
        ) from None


def make_auto(family: FamilyTemplate, options: Mapping[str, Any]) -> Backend:
    """``separable`` for separable families, otherwise ``batched`` with a fallback.

    ``options`` go to the ``batched`` backend (``max_iter``, ``chunk_size``, ...);
    ``fallback`` (default ``"clarabel"``, ``"none"`` to disable) and
    ``fallback_options`` choose the solver for its undecided problems.  The
    closed form takes no options (they are ignored for separable families).
    """
    if family.separable:
        return make_separable(family, {})
    opts = dict(options)
    opts.setdefault("fallback", "clarabel")
    return make_batched(family, opts, resolve=_resolve)
