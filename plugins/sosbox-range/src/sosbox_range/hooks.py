"""The plugin's hook implementations (entry point ``sosbox`` -> ``range``).

The ``sosbox`` command imports this module at every start, so it imports
nothing heavy: matplotlib and the mapping code load on first use (the families
need no sympy at all, see :mod:`sosbox_range.models.generated_families`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sosbox.plugin_api import hookimpl

if TYPE_CHECKING:
    from sosbox.plugin_api import CliCommand, ConstraintFamilySpec

__all__ = ["sosbox_cli_commands", "sosbox_constraint_families"]


@hookimpl
def sosbox_constraint_families() -> list[ConstraintFamilySpec]:
    """``range2d``, ``range3d`` and their bounded-error variants (built lazily)."""
    from sosbox_range.models.families import family_specs

    return family_specs()


@hookimpl
def sosbox_cli_commands() -> list[CliCommand]:
    """The ``sosbox map`` and ``sosbox calibrate`` subcommands."""
    from sosbox_range.cli import calibrate_command, locate_command
    from sosbox_range.cli.map_command import command

    return [command(), calibrate_command.command(), locate_command.command()]
