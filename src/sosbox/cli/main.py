"""``sosbox``: the command-line entry point.

Core subcommands live here; plugins add theirs through the
``sosbox_cli_commands`` hook.  Any :class:`~sosbox.errors.SosboxError` (and any
argument error) ends the command with one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NoReturn

from sosbox import __version__
from sosbox.errors import SosboxError

if TYPE_CHECKING:
    from sosbox.plugins.manager import Registry

__all__ = ["OneLineParser", "command_registry", "main"]

EXIT_USAGE = 2
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-inf(inity)?$", re.IGNORECASE)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: ``sosbox: error: ...``.

    Negative numbers in any float notation (``-1e3``, ``-inf``) are values, not
    options: no sosbox option starts with a digit or ``inf``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def command_registry() -> Registry:
    """The registry with the command line's own commands added (see :mod:`sosbox.cli.commands`)."""
    from sosbox.cli import commands
    from sosbox.plugins.manager import get_registry

    return get_registry((commands,))


def _run_plugins(args: argparse.Namespace) -> int:
    rows = command_registry().describe()
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    for kind, name, origin, text in rows:
        print(f"{kind:<{widths[0]}}  {name:<{widths[1]}}  {origin:<{widths[2]}}  {text}")
    return 0


def build_parser() -> OneLineParser:
    """The full parser, plugin subcommands included."""
    parser = OneLineParser(
        prog="sosbox", description="Guaranteed boxes from sum-of-squares certificates."
    )
    parser.add_argument("--version", action="version", version=f"sosbox {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    p = sub.add_parser(
        "plugins", help="list registered families, backends, split strategies and commands"
    )
    p.set_defaults(handler=_run_plugins)
    registry = command_registry()
    for name in registry.commands.names():
        command = registry.commands.get(name)
        cp = sub.add_parser(name, help=command.help, description=command.help)
        command.configure(cp)
        cp.set_defaults(handler=command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        status: int = args.handler(args)
        return status
    except SosboxError as exc:
        print(f"sosbox: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("sosbox: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
