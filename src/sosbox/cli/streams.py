"""The standard streams of a command: closed at start, or closed under us.

A program started with a closed standard stream (``sosbox map ... >&-``) has
no ``sys.stdout``; worse, the next file it opens gets descriptor 1, so
anything written "to standard output" later (by a child process, say) lands in
that file.  :func:`guard_standard_streams` therefore puts ``/dev/null`` on
every closed descriptor 0-2 before the command opens anything, and remembers
which were closed, so that :func:`standard_output` can refuse ``-o -`` with
one line instead of writing the result nowhere.

A reader that goes away (``sosbox map ... -o - | head -c 10``) can make a
buffered write return short, without an error (the pipe took part of the data
before it closed): :func:`write_fully` writes again until all is written, and
that next write raises :class:`BrokenPipeError`; :func:`silence_stdout` points the
descriptor at ``/dev/null`` so that the interpreter's final flush does not
fail a second time.
"""

from __future__ import annotations

import os
import sys
from typing import IO

from sosbox.errors import ConfigError

__all__ = [
    "flush_stdout",
    "guard_standard_streams",
    "silence_stdout",
    "standard_output",
    "write_fully",
]

_closed_at_start: set[int] = set()


def _is_open(fd: int) -> bool:
    try:
        os.fstat(fd)
    except OSError:
        return False
    return True


def guard_standard_streams() -> frozenset[int]:
    """Put ``/dev/null`` on each closed descriptor 0, 1, 2; return the ones that were closed."""
    for fd in (0, 1, 2):
        if _is_open(fd):
            continue
        null = os.open(os.devnull, os.O_RDWR)
        if null != fd:
            os.dup2(null, fd)
            os.close(null)
        _closed_at_start.add(fd)
    return frozenset(_closed_at_start)


def standard_output(flag: str = "-o -") -> IO[bytes]:
    """The binary standard output, for a result written with ``-o -``.

    Raises
    ------
    ConfigError
        Standard output was closed when the command started (it has none).
    """
    if 1 in _closed_at_start or sys.stdout is None or not hasattr(sys.stdout, "buffer"):
        raise ConfigError(f"{flag}: standard output is closed; write the result to a file instead")
    buffer: IO[bytes] = sys.stdout.buffer
    return buffer


def flush_stdout() -> None:
    """Flush the text standard output, if there is one (an OSError when it cannot take it)."""
    if sys.stdout is not None:
        sys.stdout.flush()


def silence_stdout() -> None:
    """Send what is left of standard output to ``/dev/null`` (after a broken pipe)."""
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
    finally:
        os.close(null)


def write_fully(fh: IO[bytes], data: bytes) -> None:
    """Write all of ``data`` to ``fh`` and flush it.

    Raises
    ------
    OSError
        The write failed; :class:`BrokenPipeError` when the reader has gone.
    """
    view = memoryview(data)
    while view:
        written = fh.write(view)
        if not written:
            raise BrokenPipeError(f"{fh!r} accepted no more data")
        view = view[written:]
    fh.flush()
