"""sosbox's own backends and split strategies, registered like any plugin's."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sosbox.backends import auto, batched, clarabel_backend, cvxpy_backend, scs_backend
from sosbox.backends.base import BackendResolver, BackendSpec, registry_resolver
from sosbox.backends.separable import make_separable
from sosbox.core.template import FamilyTemplate
from sosbox.plugins.hookspecs import hookimpl
from sosbox.splitting.strategies import BUILTIN_STRATEGIES, SplitStrategy

__all__ = ["make_batched_registered", "sosbox_backends", "sosbox_split_strategies"]


def make_batched_registered(
    family: FamilyTemplate, options: Mapping[str, Any], resolve: BackendResolver | None = None
) -> batched.BatchedBackend:
    """``batched`` whose ``fallback`` option may name any registered backend.

    The search passes ``resolve`` over its own registry; called without one
    (directly, as ``factory(family, options)``), the process registry is used.
    """
    if resolve is None:
        from sosbox.plugins.manager import get_registry

        resolve = registry_resolver(get_registry().backends.get)
    return batched.make_batched(family, options, resolve=resolve)


@hookimpl
def sosbox_backends() -> list[BackendSpec]:
    """The built-in backends."""
    return [
        BackendSpec(
            "auto",
            auto.make_auto,
            "separable where it applies, otherwise batched with a clarabel fallback (default)",
            options=auto.OPTIONS,
        ),
        BackendSpec(
            "separable",
            make_separable,
            "closed form, exact for separable families",
            options=(),
            separable_only=True,
        ),
        BackendSpec(
            "batched",
            make_batched_registered,
            "batched numpy interior points for any tiny LMI (option fallback=NAME)",
            options=batched.OPTIONS,
            wants_resolver=True,
        ),
        BackendSpec(
            "clarabel",
            clarabel_backend.make_clarabel,
            "Clarabel Python API, solver object reused",
            options=clarabel_backend.OPTIONS,
            passthrough=clarabel_backend.PASSTHROUGH,
            requires=("clarabel", "scipy"),
            check=clarabel_backend.check_options,
        ),
        BackendSpec(
            "scs",
            scs_backend.make_scs,
            "SCS Python API, workspace reused",
            options=scs_backend.OPTIONS,
            requires=("scs", "scipy"),
        ),
        BackendSpec(
            "cvxpy",
            cvxpy_backend.make_cvxpy,
            "any cvxpy solver by name (option solver=...)",
            options=cvxpy_backend.OPTIONS,
            passthrough=cvxpy_backend.PASSTHROUGH,
            requires=("cvxpy",),
        ),
    ]


@hookimpl
def sosbox_split_strategies() -> list[SplitStrategy]:
    """The built-in split strategies."""
    return list(BUILTIN_STRATEGIES)
