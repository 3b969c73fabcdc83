"""The command line's own subcommands, registered through the ``sosbox_cli_commands`` hook.

The command line passes this module to :func:`~sosbox.plugins.manager.get_registry`
as an extra plugin, so lower layers never import the command line.
"""

from __future__ import annotations

from sosbox.plugins.hookspecs import hookimpl
from sosbox.plugins.records import CliCommand

__all__ = ["PLUGIN_NAME", "sosbox_cli_commands"]

PLUGIN_NAME = "sosbox (built-in commands)"


@hookimpl
def sosbox_cli_commands() -> list[CliCommand]:
    """``sosbox search``."""
    from sosbox.cli.search_command import command

    return [command()]
