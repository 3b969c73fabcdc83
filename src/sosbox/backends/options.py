"""Declared backend options and the one validator every built-in backend uses.

A backend declares its options as :class:`OptionSpec` records (on its
:class:`~sosbox.backends.base.BackendSpec` and in its factory), and its
factory calls :func:`validate_options`: unknown keys are refused with the
list of valid ones, wrong types and out-of-range numbers with the option's
name.  A backend that forwards other keys to its solver (which checks them
itself) passes ``passthrough=True`` and gets them back separately.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sosbox.errors import ConfigError

__all__ = ["OptionSpec", "validate_options"]

_TYPE_WORDS: dict[type, str] = {
    bool: "a boolean",
    int: "an integer",
    float: "a number",
    str: "a string",
    Mapping: "a table",
}


@dataclass(frozen=True)
class OptionSpec:
    """One option of a backend.

    Attributes
    ----------
    name
        Key in ``backend_options``.
    type
        ``bool``, ``int``, ``float`` (ints accepted), ``str`` or ``Mapping`` (a table).
    default
        Value used when the key is absent; ``None`` means unset (the option
        is then optional and ``None`` is a valid value).
    help
        One line for ``sosbox plugins`` and the docs.
    minimum
        Smallest valid value of a number (floats must also be finite).
    exclusive
        The value must be strictly above ``minimum``.
    allow_none
        ``None`` is valid although the default is not (it then means "off").
    """

    name: str
    type: type
    default: Any = None
    help: str = ""
    minimum: float | None = None
    exclusive: bool = False
    allow_none: bool = False

    def describe(self) -> str:
        """``"max_iter (int >= 0, default 60): help"``."""
        kind = getattr(self.type, "__name__", str(self.type))
        if kind == "Mapping":
            kind = "table"
        if self.minimum is not None:
            kind += f" {'>' if self.exclusive else '>='} {self.minimum:g}"
        text = f"{self.name} ({kind}, default {_toml(self.default)})"
        return f"{text}: {self.help}" if self.help else text

    def check(self, backend: str, value: Any) -> Any:
        """``value`` converted to the option's type; ConfigError naming the option."""
        if value is None and self._nullable:
            return None
        converted = _converted(self.type, value)
        if converted is None or not self._in_range(converted):
            raise ConfigError(
                f"backend {backend!r}: option {self.name} must be {self._wanted()}, got {value!r}"
            )
        return converted

    def _in_range(self, value: Any) -> bool:
        if self.type is float and not math.isfinite(value) and self.minimum is not None:
            return False
        if self.minimum is None:
            return True
        return bool(value > self.minimum if self.exclusive else value >= self.minimum)

    def _wanted(self) -> str:
        word = _TYPE_WORDS.get(self.type, getattr(self.type, "__name__", str(self.type)))
        if self.minimum is not None:
            finite = " finite" if self.type is float else ""
            word = f"{word}{finite} {'>' if self.exclusive else '>='} {self.minimum:g}"
        return f"{word} or none" if self._nullable else word

    @property
    def _nullable(self) -> bool:
        return self.default is None or self.allow_none


def _toml(value: Any) -> str:
    """``value`` as written in a configuration file (``none`` for unset)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value) if isinstance(value, str) else repr(value)


def _converted(kind: type, value: Any) -> Any:
    """``value`` as ``kind`` (numpy scalars included), or None when it is of another type."""
    if kind is bool:
        return bool(value) if isinstance(value, bool | np.bool_) else None
    if isinstance(value, bool | np.bool_):
        return None
    if kind is int:
        return int(value) if isinstance(value, int | np.integer) else None
    if kind is float:
        return float(value) if isinstance(value, int | float | np.integer | np.floating) else None
    return value if isinstance(value, kind) else None


def validate_options(
    backend: str,
    specs: Sequence[OptionSpec],
    options: Mapping[str, Any],
    passthrough: bool = False,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Check ``options`` against ``specs``.

    Parameters
    ----------
    backend
        Name used in error messages.
    specs
        The declared options.
    options
        The ``backend_options`` mapping.
    passthrough
        Keep undeclared keys (for the solver to check) instead of refusing them.

    Returns
    -------
    values, extra
        Every declared option (its default when absent) and the undeclared keys.

    Raises
    ------
    ConfigError
        An undeclared key (without ``passthrough``), a wrong type or a value out of range.
    """
    if not isinstance(options, Mapping):
        raise ConfigError(f"backend {backend!r}: options must be a table, got {options!r}")
    declared = {spec.name: spec for spec in specs}
    extra = {key: value for key, value in options.items() if key not in declared}
    if extra and not passthrough:
        raise ConfigError(_unknown_message(backend, sorted(extra, key=str), sorted(declared)))
    values = {
        name: spec.check(backend, options[name]) if name in options else spec.default
        for name, spec in declared.items()
    }
    return values, extra


def _unknown_message(backend: str, unknown: list[Any], valid: list[str]) -> str:
    if not valid:
        return f"backend {backend!r} takes no options, got {', '.join(map(str, unknown))}"
    return f"backend {backend!r}: unknown option {unknown[0]!r}; valid options: {', '.join(valid)}"
