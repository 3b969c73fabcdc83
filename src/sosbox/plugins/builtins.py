"""sosbox's own backends and split strategies, registered like any plugin's."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sosbox.backends.auto import make_auto
from sosbox.backends.base import BackendFactory, BackendSpec
from sosbox.backends.batched import BatchedBackend, make_batched
from sosbox.backends.clarabel_backend import make_clarabel
from sosbox.backends.cvxpy_backend import make_cvxpy
from sosbox.backends.scs_backend import make_scs
from sosbox.backends.separable import make_separable
from sosbox.core.template import FamilyTemplate
from sosbox.plugins.hookspecs import hookimpl
from sosbox.splitting.strategies import BUILTIN_STRATEGIES, SplitStrategy

__all__ = ["make_batched_registered", "sosbox_backends", "sosbox_split_strategies"]


def _registered_factory(name: str) -> BackendFactory:
    """The factory of any registered backend (for ``batched``'s ``fallback`` option)."""
    from sosbox.plugins.manager import get_registry

    return get_registry().backends.get(name).factory  # type: ignore[no-any-return]


def make_batched_registered(family: FamilyTemplate, options: Mapping[str, Any]) -> BatchedBackend:
    """``batched`` whose ``fallback`` option may name any registered backend."""
    return make_batched(family, options, resolve=_registered_factory)


@hookimpl
def sosbox_backends() -> list[BackendSpec]:
    """The built-in backends."""
    return [
        BackendSpec(
            "auto",
            make_auto,
            "separable where it applies, otherwise batched with a clarabel fallback (default)",
        ),
        BackendSpec("separable", make_separable, "closed form, exact for separable families"),
        BackendSpec(
            "batched",
            make_batched_registered,
            "batched numpy interior points for any tiny LMI (option fallback=NAME)",
        ),
        BackendSpec("clarabel", make_clarabel, "Clarabel Python API, solver object reused"),
        BackendSpec("scs", make_scs, "SCS Python API, workspace reused"),
        BackendSpec("cvxpy", make_cvxpy, "any cvxpy solver by name (option solver=...)"),
    ]


@hookimpl
def sosbox_split_strategies() -> list[SplitStrategy]:
    """The built-in split strategies."""
    return list(BUILTIN_STRATEGIES)
