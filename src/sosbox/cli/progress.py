"""The terminal side of progress: ``-q``/``-v``, log lines on stderr, the tqdm status bar.

Commands that search (``sosbox search``, ``sosbox map``) take
:func:`add_verbosity_flags` and run inside :func:`console`, which attaches a
handler to the ``sosbox`` logger for the command's duration (a library never
configures logging: :mod:`sosbox` only adds a ``NullHandler``):

* default: warnings only, and a bar or status line on stderr when it is a
  terminal (never in a pipe or a file);
* ``-q``: no bar (and, the command decides, no table);
* ``-v``: ``INFO`` lines, one per level of every search (from the engine's
  :class:`~sosbox.engine.progress.LevelReport`) and one per result;
* ``-vv``: ``DEBUG`` lines too (each search's counters).

Colour (the bar, the ``sosbox:`` prefix of log lines) only on a terminal and
never when ``NO_COLOR`` is set and not empty (https://no-color.org).  tqdm is
imported only when a bar is shown.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sosbox.engine.progress import LevelReport

__all__ = [
    "ConsoleHandler",
    "LogFormatter",
    "ProgressDisplay",
    "add_verbosity_flags",
    "console",
    "use_colour",
    "verbosity",
]

#: ANSI SGR codes of the ``sosbox:`` tag from each record level up: red, yellow, cyan, dim.
_COLOURS = ((logging.ERROR, "31"), (logging.WARNING, "33"), (logging.INFO, "36"), (0, "2"))
#: Logger level per verbosity (-1: ``-q``, 0: default, 1: ``-v``, 2: ``-vv``).
_LEVELS = {-1: logging.WARNING, 0: logging.WARNING, 1: logging.INFO, 2: logging.DEBUG}


def use_colour(stream: IO[str], environ: Mapping[str, str] | None = None) -> bool:
    """Whether to colour what goes to ``stream``: a terminal, and ``NO_COLOR`` unset or empty."""
    env = os.environ if environ is None else environ
    isatty = getattr(stream, "isatty", None)
    return bool(callable(isatty) and isatty() and not env.get("NO_COLOR"))


def add_verbosity_flags(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup, quiet_help: str
) -> None:
    """Add ``-q/--quiet`` (help ``quiet_help``) and ``-v/--verbose`` (repeatable), exclusive."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", action="store_true", help=quiet_help)
    group.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="log one line per search level and per result to stderr; -vv: debug lines too",
    )


def verbosity(args: argparse.Namespace) -> int:
    """-1 for ``-q``, else the number of ``-v`` (at most 2)."""
    if getattr(args, "quiet", False):
        return -1
    return min(int(getattr(args, "verbose", 0) or 0), 2)


class LogFormatter(logging.Formatter):
    """``sosbox: MESSAGE``; ``sosbox: warning: MESSAGE`` from warnings up; coloured if asked."""

    def __init__(self, colour: bool) -> None:
        super().__init__()
        self.colour = colour

    def format(self, record: logging.LogRecord) -> str:
        """The line of ``record`` (exception text, if any, on the lines after)."""
        message = super().format(record)
        tag = "sosbox: "
        if record.levelno >= logging.WARNING:
            tag += f"{record.levelname.lower()}: "
        if self.colour:
            code = next(c for floor, c in _COLOURS if record.levelno >= floor)
            tag = f"\x1b[{code}m{tag}\x1b[0m"
        return tag + message


class ConsoleHandler(logging.StreamHandler[IO[str]]):
    """A stream handler that clears a tqdm bar while it writes a line (the bar is redrawn)."""

    def __init__(self, stream: IO[str]) -> None:
        super().__init__(stream)
        self.bar: Any = None

    def emit(self, record: logging.LogRecord) -> None:
        """Write ``record``, around the bar if one is shown."""
        if self.bar is None:
            super().emit(record)
            return
        with self.bar.external_write_mode(file=self.stream):
            super().emit(record)


@contextmanager
def console(level: int, stream: IO[str] | None = None) -> Iterator[ConsoleHandler]:
    """Log records of the ``sosbox`` loggers to ``stream`` (stderr) at verbosity ``level``.

    The handler and the logger's level are removed and restored on exit, so
    a command run in-process (tests, ``main([...])``) leaves logging as it was.
    """
    out = sys.stderr if stream is None else stream
    handler = ConsoleHandler(out)
    handler.setFormatter(LogFormatter(use_colour(out)))
    logger = logging.getLogger("sosbox")
    previous = logger.level
    logger.setLevel(_LEVELS[max(-1, min(level, 2))])
    logger.addHandler(handler)
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        logger.setLevel(previous)


class ProgressDisplay:
    """In-search progress on a terminal: a tqdm bar (``total`` items) or a status line.

    The bar is shown only when ``stream`` is a terminal and ``level >= 0``
    (not ``-q``); its postfix shows the running search (label, level, boxes
    alive, tests, elapsed).  At ``-v`` each level is also logged, on
    ``logger``, as one ``INFO`` line.

    Parameters
    ----------
    logger
        Where the per-level lines go (e.g. ``sosbox.range``).
    level
        Verbosity (:func:`verbosity`).
    total
        Items the bar counts (e.g. beacons); None: a status line without a bar.
    desc, unit
        The bar's label and item name.
    handler
        The :func:`console` handler: it clears the bar while it writes a line.
    stream
        Where the bar goes (default: the handler's stream, else stderr).
    """

    def __init__(
        self,
        logger: logging.Logger,
        level: int,
        *,
        total: int | None = None,
        desc: str = "search",
        unit: str = "level",
        handler: ConsoleHandler | None = None,
        stream: IO[str] | None = None,
    ) -> None:
        self.logger = logger
        self.handler = handler
        out = stream or (handler.stream if handler is not None else sys.stderr)
        isatty = getattr(out, "isatty", None)
        self.bar: Any = None
        if level >= 0 and callable(isatty) and isatty():
            from tqdm import tqdm

            tqdm.monitor_interval = 0  # no monitor thread: worker processes are forked
            fmt = None if total is not None else "{desc}{postfix}"
            self.bar = tqdm(
                total=total,
                desc=desc,
                unit=unit,
                file=out,
                leave=False,
                bar_format=fmt,
                colour="green" if use_colour(out) else None,
            )
            if handler is not None:
                handler.bar = self.bar

    def level(self, report: LevelReport, label: str | None = None) -> None:
        """Show the search's state after a level: the bar's postfix, and an ``INFO`` line."""
        if self.bar is not None:
            prefix = f"{label} " if label else ""
            self.bar.set_postfix_str(
                f"{prefix}level {report.level} alive {report.alive} "
                f"tests {report.tests} {report.elapsed:.1f}s"
            )
        if self.logger.isEnabledFor(logging.INFO):
            prefix = f"{label}: " if label else ""
            self.logger.info("%s%s", prefix, report.describe())

    def advance(self, text: str | None = None, postfix: str | None = None) -> None:
        """One item done: the bar counts it (``postfix`` replaces the bar's postfix, if
        given); ``text`` is logged as an ``INFO`` line.
        """
        if self.bar is not None:
            if postfix is not None:
                self.bar.set_postfix_str(postfix, refresh=False)
            self.bar.update(1)
        if text is not None:
            self.logger.info("%s", text)

    def close(self) -> None:
        """Remove the bar from the terminal."""
        if self.bar is not None:
            if self.handler is not None:
                self.handler.bar = None
            self.bar.close()
            self.bar = None

    def __enter__(self) -> ProgressDisplay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
