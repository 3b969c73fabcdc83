"""sosbox's own backends and split strategies, registered like any plugin's."""

from __future__ import annotations

from sosbox.backends.auto import make_auto
from sosbox.backends.base import BackendSpec
from sosbox.backends.clarabel_backend import make_clarabel
from sosbox.backends.cvxpy_backend import make_cvxpy
from sosbox.backends.scs_backend import make_scs
from sosbox.backends.separable import make_separable
from sosbox.plugins.hookspecs import hookimpl
from sosbox.splitting.strategies import BUILTIN_STRATEGIES, SplitStrategy

__all__ = ["sosbox_backends", "sosbox_split_strategies"]


@hookimpl
def sosbox_backends() -> list[BackendSpec]:
    """The built-in backends."""
    return [
        BackendSpec("auto", make_auto, "separable where it applies, otherwise clarabel (default)"),
        BackendSpec("separable", make_separable, "closed form, exact for separable families"),
        BackendSpec("clarabel", make_clarabel, "Clarabel Python API, solver object reused"),
        BackendSpec("scs", make_scs, "SCS Python API, workspace reused"),
        BackendSpec("cvxpy", make_cvxpy, "any cvxpy solver by name (option solver=...)"),
    ]


@hookimpl
def sosbox_split_strategies() -> list[SplitStrategy]:
    """The built-in split strategies."""
    return list(BUILTIN_STRATEGIES)
