"""The hooks a sosbox plugin can implement.

A plugin is a module (or object) with functions decorated by
:data:`hookimpl`, advertised through the ``sosbox`` entry-point group::

    # pyproject.toml of the plugin distribution
    [project.entry-points.sosbox]
    myplugin = "myplugin.hooks"

    # myplugin/hooks.py
    import sympy
    from sosbox import QuadraticConstraint, hookimpl
    from sosbox.plugins import ConstraintFamilySpec

    @hookimpl
    def sosbox_constraint_families():
        def build():
            x, y, a, b = sympy.symbols("x y a b")
            return QuadraticConstraint("line", (x, y), (a, b), a * x + b * y - 1).template
        return [ConstraintFamilySpec("line", build, "a x + b y = 1")]

Every hook returns a list of records; names must be unique across all
plugins, built-ins included.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:
    from sosbox.backends.base import BackendSpec
    from sosbox.plugins.records import CliCommand, ConstraintFamilySpec
    from sosbox.splitting.strategies import SplitStrategy

PROJECT = "sosbox"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

__all__ = ["PROJECT", "hookimpl", "hookspec"]


@hookspec
def sosbox_constraint_families() -> list[ConstraintFamilySpec]:  # type: ignore[empty-body]
    """Constraint families this plugin provides.

    Example: ``return [ConstraintFamilySpec("range2d", build_range2d, "r^2 = |x - p|^2")]``.
    """


@hookspec
def sosbox_backends() -> list[BackendSpec]:  # type: ignore[empty-body]
    """Backends this plugin provides.

    Example: ``return [BackendSpec("mysolver", make_mysolver, "my LMI solver")]`` where
    ``make_mysolver(family, options)`` returns an object with ``name`` and
    ``decide(problems) -> Decisions``.
    """


@hookspec
def sosbox_split_strategies() -> list[SplitStrategy]:  # type: ignore[empty-body]
    """Split strategies this plugin provides.

    Example: ``return [SplitStrategy("thirds", split_in_thirds, "3^n children")]`` where
    ``split_in_thirds(lo, hi)`` maps ``(M, n)`` corners to ``(M, C, n)`` children
    that cover each parent.
    """


@hookspec
def sosbox_cli_commands() -> list[CliCommand]:  # type: ignore[empty-body]
    """``sosbox`` subcommands this plugin provides.

    Example: ``return [CliCommand("map", "map beacons", add_map_arguments, run_map)]``.
    """
