"""'Did you mean ...?' for a mistyped name: a flag, a setting, a registered name."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["close_match", "did_you_mean", "unknown_name"]

#: :func:`difflib.get_close_matches`' similarity cutoff (its default).
CUTOFF = 0.6


def close_match(word: object, choices: Iterable[object]) -> str | None:
    """The choice most like ``word`` (compared as text), or None if none is close."""
    names = [str(c) for c in choices]
    found = difflib.get_close_matches(str(word), names, n=1, cutoff=CUTOFF)
    return found[0] if found else None


def did_you_mean(word: object, choices: Iterable[object], quote: bool = True) -> str:
    """``"; did you mean 'X'?"`` for the closest choice, or ``""``.

    ``quote=False`` leaves the name bare (a flag: ``--min-size``).
    """
    match = close_match(word, choices)
    if match is None:
        return ""
    return f"; did you mean {match!r}?" if quote else f"; did you mean {match}?"


def unknown_name(head: str, word: object, choices: Iterable[object], rest: str) -> str:
    """``"{head}; did you mean 'X'? ({rest})"``, or ``"{head}; {rest}"`` when no choice is close.

    ``head`` names the unknown word (``"unknown backend 'clarabl'"``), ``rest``
    lists the valid ones (``"available: auto, batched, ..."``).
    """
    suggestion = did_you_mean(word, choices)
    return f"{head}{suggestion} ({rest})" if suggestion else f"{head}; {rest}"
