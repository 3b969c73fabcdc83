"""The default backend: closed form where it is exact, batched interior points otherwise.

Separable families are decided by the closed form (:mod:`sosbox.backends.separable`);
every other family by :mod:`sosbox.backends.batched`, whose undecided problems
(near-ties, rare) go to a fallback SDP solver, Clarabel by default.  The
result's ``backend_info["chosen"]`` says which (``separable`` or
``batched+clarabel``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from sosbox.backends.base import Backend, BackendFactory
from sosbox.backends.batched import OPTIONS as BATCHED_OPTIONS
from sosbox.backends.batched import make_batched
from sosbox.backends.clarabel_backend import make_clarabel
from sosbox.backends.cvxpy_backend import make_cvxpy
from sosbox.backends.options import validate_options
from sosbox.backends.scs_backend import make_scs
from sosbox.backends.separable import make_separable
from sosbox.core.template import FamilyTemplate
from sosbox.errors import ConfigError

__all__ = ["FALLBACKS", "OPTIONS", "make_auto"]

#: Solver backends ``auto`` can send undecided problems to (option ``fallback``).
FALLBACKS: dict[str, BackendFactory] = {
    "clarabel": make_clarabel,
    "scs": make_scs,
    "cvxpy": make_cvxpy,
}

#: ``batched``'s options, with ``fallback`` defaulting to ``"clarabel"``.
OPTIONS = tuple(
    dataclasses.replace(
        option,
        default="clarabel",
        allow_none=True,
        help=f"solver for the undecided problems: {', '.join(FALLBACKS)} or none",
    )
    if option.name == "fallback"
    else option
    for option in BATCHED_OPTIONS
)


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

    ``options`` (see :data:`OPTIONS`) go to the ``batched`` backend; for
    separable families they are checked, then unused (the closed form takes none).
    """
    values, _ = validate_options("auto", OPTIONS, options)
    if values["fallback"] not in (None, "", "none"):
        _resolve(values["fallback"])
    if family.separable:
        return make_separable(family, {})
    return make_batched(family, values, resolve=_resolve)
