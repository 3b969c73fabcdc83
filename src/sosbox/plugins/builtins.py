"""sosbox's own backends and split strategies, registered like any plugin's."""

from __future__ import annotations

from sosbox.backends import auto, batched, clarabel_backend, cvxpy_backend, scs_backend
from sosbox.backends.base import BackendSpec
from sosbox.backends.separable import make_separable
from sosbox.plugins.hookspecs import hookimpl
from sosbox.splitting.strategies import BUILTIN_STRATEGIES, SplitStrategy

__all__ = ["sosbox_backends", "sosbox_split_strategies"]


@hookimpl
def sosbox_backends() -> list[BackendSpec]:
    """The built-in backends."""
    return [
        BackendSpec(
            "auto",
            auto.make_auto,
            "separable where it applies, otherwise batched with a clarabel fallback (default)",
            options=auto.OPTIONS,
            wants_resolver=True,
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
            batched.make_batched,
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
