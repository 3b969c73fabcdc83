"""``sosbox``: the command-line entry point.

Core subcommands live here; plugins add theirs through the
``sosbox_cli_commands`` hook.  Any :class:`~sosbox.errors.SosboxError` (and any
argument error) ends the command with one line on stderr and exit status 2;
Ctrl-C with ``sosbox: interrupted`` and 130, SIGTERM with ``sosbox: terminated``
and 143 (both unwind the command, so partial output files are removed).

``--version`` never loads a plugin; ``--disable-plugin NAME`` (before the
command, repeatable) skips an entry-point plugin by entry-point or
distribution name, for every registry the command builds (it extends
``SOSBOX_DISABLE_PLUGINS`` while the command runs).  A skipped broken plugin
is reported as one ``sosbox: warning: ...`` line.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from functools import cache
from types import FrameType
from typing import TYPE_CHECKING, Any, NoReturn

from sosbox import __version__
from sosbox.cli.streams import flush_stdout, guard_standard_streams, silence_stdout
from sosbox.core.suggest import close_match, did_you_mean
from sosbox.errors import SosboxError

if TYPE_CHECKING:
    from sosbox.plugins.manager import Registry

__all__ = ["OneLineParser", "Terminated", "command_registry", "main"]

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 128 + signal.SIGTERM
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

    def parse_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> argparse.Namespace:
        """argparse's, with "did you mean" for a mistyped flag (of the chosen subcommand too)."""
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            hint = _flag_hint(extras, self._option_strings(parsed))
            self.error(f"unrecognized arguments: {' '.join(extras)}{hint}")
        return parsed

    def _option_strings(self, parsed: argparse.Namespace) -> list[str]:
        """This parser's flags and those of the subcommand ``parsed`` chose."""
        flags = list(self._option_string_actions)
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                chosen = action.choices.get(str(getattr(parsed, action.dest, None)))
                if isinstance(chosen, OneLineParser):
                    flags += chosen._option_strings(parsed)
        return flags

    def _check_value(self, action: argparse.Action, value: Any) -> None:
        """argparse's check of a choice (or a subcommand), with "did you mean" for a near miss."""
        choices = action.choices
        if choices is not None and value not in choices:
            suggestion = did_you_mean(value, choices)
            if suggestion:
                listed = ", ".join(map(repr, choices))
                message = f"invalid choice: {value!r}{suggestion} (choose from {listed})"
                raise argparse.ArgumentError(action, message)
        super()._check_value(action, value)


def _flag_hint(extras: Sequence[str], flags: Sequence[str]) -> str:
    """``"; did you mean --min-size?"`` for the unrecognized flags close to a known one."""
    pairs = []
    for token in extras:
        if token.startswith("-") and not _NEGATIVE_NUMBER.match(token):
            given = token.partition("=")[0]
            match = close_match(given, flags)
            if match is not None:
                pairs.append((given, match))
    if not pairs:
        return ""
    if len(pairs) == 1:
        return f"; did you mean {pairs[0][1]}?"
    return "; did you mean " + ", ".join(f"{m} for {g}" for g, m in pairs) + "?"


#: The examples ending ``sosbox plugins --help``.
PLUGINS_EXAMPLES = """\
examples:
  sosbox plugins                     # one line per registered name, with its origin
  sosbox plugins -v                  # and each backend's options, for [backend_options.NAME]
  sosbox --disable-plugin range plugins   # without the entry-point plugin 'range'
"""


def command_registry() -> Registry:
    """The registry with the command line's own commands added (see :mod:`sosbox.cli.commands`)."""
    from sosbox.cli import commands
    from sosbox.plugins.manager import get_registry

    return get_registry((commands,))


def _run_plugins(args: argparse.Namespace) -> int:
    registry = command_registry()
    rows = registry.describe()
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    for kind, name, origin, text in rows:
        print(f"{kind:<{widths[0]}}  {name:<{widths[1]}}  {origin:<{widths[2]}}  {text}")
        describe = getattr(registry.backends.records.get(name), "describe", None)
        if args.verbose and kind == registry.backends.kind and callable(describe):
            for line in str(describe()).splitlines()[1:]:  # line 0 is the description
                print(f"  {line}")
    return 0


#: The examples ending ``sosbox --help``.
EXAMPLES = """\
examples:
  sosbox plugins -v                  # families, backends (with their options), commands
  sosbox search --help               # any registered family over a box, from a CSV
  sosbox --disable-plugin range plugins   # as if the range plugin were not installed

Each command's --help ends with examples of its own.  Exit status: 0 success,
1 a result without an answer (a hint line says what to try), 2 bad input.
"""

#: Help output that keeps the line breaks of descriptions and examples.
HelpFormatter = argparse.RawDescriptionHelpFormatter


def build_parser() -> OneLineParser:
    """The full parser, plugin subcommands included.

    Every subcommand's parser keeps the line breaks of its epilog (the
    ``examples:`` a command's ``configure`` sets as ``parser.epilog``).
    """
    parser = OneLineParser(
        prog="sosbox",
        description="Guaranteed boxes from sum-of-squares certificates.",
        epilog=EXAMPLES,
        formatter_class=HelpFormatter,
        allow_abbrev=False,  # global options are read before this parser exists
    )
    parser.add_argument("--version", action="version", version=f"sosbox {__version__}")
    parser.add_argument(
        "--disable-plugin",
        action="append",
        metavar="NAME",
        help="do not load this entry-point plugin (entry-point or distribution name); "
        "repeatable, before the command (default: none; also the comma-separated "
        "SOSBOX_DISABLE_PLUGINS)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    p = sub.add_parser(
        "plugins",
        help="list registered families, backends, split strategies and commands",
        description="List every registered constraint family, backend, split strategy and "
        "command, one line each: kind, name, origin (built-in or the distribution and entry "
        "point that registered it), description.",
        epilog=PLUGINS_EXAMPLES,
        formatter_class=HelpFormatter,
    )
    p.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="also list each backend's requirements and options (type, default, meaning)",
    )
    p.set_defaults(handler=_run_plugins)
    registry = command_registry()
    for name in registry.commands.names():
        command = registry.commands.get(name)
        cp = sub.add_parser(
            name, help=command.help, description=command.help, formatter_class=HelpFormatter
        )
        command.configure(cp)
        cp.set_defaults(handler=command.run)
    return parser


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM: the command unwinds as on Ctrl-C."""


def _global_options(argv: Sequence[str]) -> tuple[bool, list[str]]:
    """Whether ``--version`` is given before the command, and the ``--disable-plugin`` names."""
    version, disabled = False, []
    k = 0
    while k < len(argv) and argv[k].startswith("-") and argv[k] != "--":
        token = argv[k]
        version |= token == "--version"
        if token == "--disable-plugin" and k + 1 < len(argv):
            k += 1
            disabled.append(argv[k])
        elif token.startswith("--disable-plugin="):
            disabled.append(token.partition("=")[2])
        k += 1
    return version, disabled


@contextmanager
def _disabled(names: list[str]) -> Iterator[None]:
    """``SOSBOX_DISABLE_PLUGINS`` extended by ``names`` (restored afterwards)."""
    from sosbox.plugins.manager import DISABLE_ENV

    previous = os.environ.get(DISABLE_ENV)
    if names:
        os.environ[DISABLE_ENV] = ",".join([*filter(None, [previous]), *names])
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop(DISABLE_ENV, None)
        else:
            os.environ[DISABLE_ENV] = previous


@contextmanager
def _one_line_plugin_warnings() -> Iterator[None]:
    """Show each plugin warning once, as one ``sosbox: warning: ...`` line on stderr.

    Once: a command may build several registries (with and without the
    command line's own commands), each loading the plugins.
    """
    from sosbox.plugins.manager import PluginWarning

    with warnings.catch_warnings():
        shown = warnings.showwarning
        seen: set[str] = set()

        def show(message: Warning | str, category: type[Warning], *args: Any, **kw: Any) -> None:
            if not issubclass(category, PluginWarning):
                shown(message, category, *args, **kw)
            elif str(message) not in seen:
                seen.add(str(message))
                print(f"sosbox: warning: {message}", file=sys.stderr)

        warnings.showwarning = show
        warnings.simplefilter("always", PluginWarning)
        yield


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise Terminated


_mask_before_fork: list[set[int | signal.Signals]] = []


def _before_fork() -> None:
    # A forked child must not inherit _terminate: a SIGTERM reaching it before
    # it resets the handler would be lost.  Held back across the fork, the
    # signal is delivered in the child only once SIG_DFL is in place.
    if signal.getsignal(signal.SIGTERM) is _terminate:
        _mask_before_fork.append(signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM}))


def _after_fork_in_parent() -> None:
    if _mask_before_fork:
        signal.pthread_sigmask(signal.SIG_SETMASK, _mask_before_fork.pop())


def _after_fork_in_child() -> None:
    if _mask_before_fork:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_SETMASK, _mask_before_fork.pop())


@cache
def _install_fork_hooks() -> None:
    """Register the fork hooks once per process, on the first command (not at import)."""
    os.register_at_fork(
        before=_before_fork,
        after_in_parent=_after_fork_in_parent,
        after_in_child=_after_fork_in_child,
    )


@contextmanager
def _sigterm_unwinds() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` in the main thread (previous handler restored)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _install_fork_hooks()
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    Standard output that cannot take what a command prints (a full disk, a
    reader that left) is one line on stderr and exit status 2, flushed here
    so that it is not lost in the interpreter's last flush.
    """
    guard_standard_streams()
    try:
        try:
            status = _run(list(sys.argv[1:] if argv is None else argv))
        except SystemExit:  # argparse's --help, usage errors
            flush_stdout()
            raise
        flush_stdout()
        return status
    except OSError as exc:
        silence_stdout()
        print(
            f"sosbox: error: cannot write to standard output ({exc.strerror or exc})",
            file=sys.stderr,
        )
        return EXIT_USAGE


def _run(arguments: list[str]) -> int:
    version, disabled = _global_options(arguments)
    if version:
        print(f"sosbox {__version__}")
        return 0
    try:
        with _sigterm_unwinds(), _disabled(disabled), _one_line_plugin_warnings():
            parser = build_parser()
            args = parser.parse_args(arguments)
            status: int = args.handler(args)
            return status
    except SosboxError as exc:
        print(f"sosbox: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Terminated:
        print("sosbox: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("sosbox: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
