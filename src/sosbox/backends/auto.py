"""The default backend: closed form where it is exact, batched interior points otherwise.

Separable families are decided by the closed form (:mod:`sosbox.backends.separable`);
every other family by :mod:`sosbox.backends.batched`, whose undecided problems
(near-ties, rare) go to a fallback solver backend of the search's registry,
Clarabel by default.  The result's ``backend_info["chosen"]`` says which
(``separable`` or ``batched+clarabel``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from sosbox.backends.base import Backend, BackendResolver, fallback_factory
from sosbox.backends.batched import OPTIONS as BATCHED_OPTIONS
from sosbox.backends.batched import with_fallback
from sosbox.backends.options import validate_options
from sosbox.backends.separable import make_separable
from sosbox.core.template import FamilyTemplate

__all__ = ["DEFAULT_FALLBACK", "OPTIONS", "make_auto"]

#: The solver backend ``auto`` sends undecided problems to unless told otherwise.
DEFAULT_FALLBACK = "clarabel"

#: ``batched``'s options, with ``fallback`` defaulting to :data:`DEFAULT_FALLBACK`.
OPTIONS = tuple(
    dataclasses.replace(
        option,
        default=DEFAULT_FALLBACK,
        allow_none=True,
        help="registered solver backend for the undecided problems; none: no fallback",
    )
    if option.name == "fallback"
    else option
    for option in BATCHED_OPTIONS
)


def make_auto(
    family: FamilyTemplate, options: Mapping[str, Any], resolve: BackendResolver | None = None
) -> Backend:
    """``separable`` for separable families, otherwise ``batched`` with a fallback.

    ``options`` (see :data:`OPTIONS`) go to the ``batched`` backend; for
    separable families they are checked, then unused (the closed form takes
    none).  The fallback is looked up by ``resolve`` in the search's registry
    (:func:`~sosbox.backends.base.fallback_factory`); without ``resolve`` (a
    direct call) a separable family needs none.
    """
    values, _ = validate_options("auto", OPTIONS, options)
    if family.separable:
        if resolve is not None:
            fallback_factory("backend 'auto'", values["fallback"], resolve)
        return make_separable(family, {})
    return with_fallback("auto", family, values, resolve)
