"""The command-line flags of the search settings, shared by every command that searches.

``sosbox search`` and plugin commands such as ``sosbox map`` add the same flags
with :func:`add_search_flags` and turn the given ones into
:class:`~sosbox.core.settings.Settings` overrides with
:func:`settings_overrides`, so a new setting reaches every command at once.

A flag's argparse default is None ("not given"), so the precedence
defaults < ``--config`` file < flags holds; the help shows the built-in default.
``backend_options`` (a table), ``min_width`` (one entry per unknown),
``record_explored`` and ``inner_boxes`` stay in the config file.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from sosbox.core.numbers import parse_float, parse_int, syntax_note
from sosbox.core.settings import _ON_BACKEND_ERROR, _VERIFY_MODES, Settings
from sosbox.errors import ConfigError

__all__ = [
    "FLAG_FOR",
    "SEARCH_FLAGS",
    "SearchFlag",
    "add_search_flags",
    "apply_overrides",
    "float_flag",
    "int_flag",
    "settings_overrides",
]


def float_flag(text: str) -> float:
    """argparse ``type`` of a number flag: :func:`~sosbox.core.numbers.parse_float`'s syntax.

    ``1_0`` and non-ASCII digits are refused (``float`` takes them), with
    argparse's own message ``invalid float value: '...'`` and the reason.
    """
    try:
        return parse_float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid float value: {text!r}{syntax_note(text)}"
        ) from None


def int_flag(text: str) -> int:
    """argparse ``type`` of an integer flag: decimal digits only (``1_000`` is refused)."""
    try:
        return parse_int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid int value: {text!r}{syntax_note(text)}"
        ) from None


@dataclass(frozen=True)
class SearchFlag:
    """One ``--flag`` setting one :class:`~sosbox.core.settings.Settings` field."""

    field: str
    flag: str
    help: str
    type: Callable[[str], Any] = str
    metavar: str | None = None
    choices: tuple[str, ...] | None = None

    @property
    def dest(self) -> str:
        """The attribute of the parsed namespace (argparse's default for ``flag``)."""
        return self.flag.lstrip("-").replace("-", "_")

    @property
    def default(self) -> Any:
        """The field's built-in default."""
        return next(f.default for f in fields(Settings) if f.name == self.field)


SEARCH_FLAGS: tuple[SearchFlag, ...] = (
    SearchFlag("backend", "--backend", "backend deciding positivity (see `sosbox plugins`)",
               metavar="NAME"),
    SearchFlag("split", "--split", "split strategy", metavar="NAME"),
    SearchFlag("fallback_split", "--fallback-split",
               "split for dead ends, boxes none of whose children survive ('none': off)",
               metavar="NAME"),
    SearchFlag("outlier_fraction", "--outliers",
               "tolerated outlier share: a box survives while at most floor(FRACTION * N) "
               "of the N measurements are certified inconsistent with it",
               type=float_flag, metavar="FRACTION"),
    SearchFlag("min_size", "--min-size", "stop splitting boxes of this size: the product of the "
               "widths, in the unknowns' units (m^2 for a 2D position in metres)",
               type=float_flag, metavar="SIZE"),
    SearchFlag("verify", "--verify", "certificate verification", choices=_VERIFY_MODES),
    SearchFlag("max_boxes", "--max-boxes", "guard: stop after evaluating N boxes",
               type=int_flag, metavar="N"),
    SearchFlag("time_budget", "--time-budget", "guard: stop after this many seconds",
               type=float_flag, metavar="SECONDS"),
    SearchFlag("on_backend_error", "--on-backend-error",
               "a backend call that fails: stop the search, or leave its pairs undecided",
               choices=_ON_BACKEND_ERROR),
)  # fmt: skip

#: Settings field -> the flag that sets it.
FLAG_FOR = {f.field: f.flag for f in SEARCH_FLAGS}


def _shown(value: Any) -> str:
    return "none" if value is None else str(value)


def add_search_flags(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    *,
    include: Iterable[str] | None = None,
    help: Mapping[str, str] | None = None,
) -> None:
    """Add the flags of the search settings to ``parser`` (a parser or an argument group).

    Parameters
    ----------
    include
        Settings fields whose flags to add (default: all of :data:`SEARCH_FLAGS`).
    help
        Settings field -> help text replacing the generic one (the default is
        appended either way).
    """
    wanted = set(FLAG_FOR) if include is None else set(include)
    unknown = sorted(wanted - set(FLAG_FOR))
    if unknown:
        raise ValueError(f"no search flag sets {unknown[0]!r}; flags: {', '.join(FLAG_FOR)}")
    texts = dict(help or {})
    for spec in SEARCH_FLAGS:
        if spec.field not in wanted:
            continue
        text = texts.get(spec.field, spec.help).replace("%", "%%")
        parser.add_argument(
            spec.flag,
            type=spec.type,
            metavar=spec.metavar,
            choices=spec.choices,
            default=None,
            help=f"{text} (default: {_shown(spec.default)})",
        )


def settings_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Settings field -> value of every search flag given on the command line.

    Flags the parser does not have, and flags not given (None), are left out.
    """
    out = {}
    for spec in SEARCH_FLAGS:
        value = getattr(args, spec.dest, None)
        if value is not None:
            out[spec.field] = value
    return out


def apply_overrides(settings: Settings, overrides: Mapping[str, Any]) -> Settings:
    """``settings`` with ``overrides`` applied one by one; an invalid value names its flag.

    Entries whose value is None are skipped (not given).  Keys without a flag
    (``record_explored``) are named as themselves.
    """
    for key, value in overrides.items():
        if value is None:
            continue
        flag = FLAG_FOR.get(key, key)
        try:
            settings = settings.updated({key: value}, source=flag)
        except ConfigError as exc:
            raise ConfigError(f"{flag}: {exc}") from None
    return settings
