"""The plugin's hook implementation (entry point ``sosbox`` -> ``paper``).

The ``sosbox`` command imports this module at every start, so it imports
nothing heavy: the experiments and the report load on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sosbox.plugin_api import hookimpl

if TYPE_CHECKING:
    from sosbox.plugin_api import CliCommand

__all__ = ["sosbox_cli_commands"]


@hookimpl
def sosbox_cli_commands() -> list[CliCommand]:
    """The ``sosbox reproduce`` subcommand."""
    from sosbox_paper.reproduce import command

    return [command()]
