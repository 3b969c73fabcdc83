"""Declared backend options and the one validator every built-in backend uses.

A backend declares its options as :class:`OptionSpec` records (on its
:class:`~sosbox.backends.base.BackendSpec` and in its factory), and its
factory calls :func:`validate_options`: unknown keys are refused with the
list of valid ones, wrong types and out-of-range numbers with the option's
name.  A backend that forwards other keys to its solver (which checks them
itself) passes ``passthrough=True`` and gets them back separately.

:func:`options_for` picks the options of the chosen backend out of the
``backend_options`` setting, which holds either one table per backend
(``[backend_options.clarabel]``, ``[backend_options.scs]``, ...) or, the
earlier form, the chosen backend's options themselves.  It validates every
table that names a registered backend, used by this search or not
(:func:`check_tables`): declared options by type and range, the others by the
backend's ``check`` (Clarabel's settings), so a typo never waits for the day
its backend is chosen.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sosbox.core.suggest import unknown_name
from sosbox.errors import ConfigError

__all__ = ["DELEGATES", "OptionSpec", "check_tables", "options_for", "validate_options"]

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


def _unknown_message(backend: str, keys: list[Any], valid: list[str]) -> str:
    if not valid:
        return f"backend {backend!r} takes no options, got {', '.join(map(str, keys))}"
    head = f"backend {backend!r}: unknown option {keys[0]!r}"
    return unknown_name(head, keys[0], valid, f"valid options: {', '.join(valid)}")


#: Backend -> the backend whose options it takes as its own (its table applies on top).
DELEGATES: dict[str, str] = {"auto": "batched"}


def options_for(
    chosen: str, options: Mapping[str, Any], specs: Mapping[str, Any]
) -> dict[str, Any]:
    """The options to pass to the factory of backend ``chosen``.

    ``options`` is the ``backend_options`` setting in one of two forms:

    * *per backend*: every key names a registered backend and holds its table.
      ``chosen`` gets its own table (``auto`` gets ``batched``'s table with its
      own on top, see :data:`DELEGATES`), and a backend with ``fallback`` and
      ``fallback_options`` options gets its fallback's table as
      ``fallback_options`` unless it sets them itself.  Every table is
      validated, chosen or not (:func:`check_tables`);
    * *flat* (no key names a registered backend): the options of ``chosen``,
      validated as its table would be and passed unchanged.

    Parameters
    ----------
    chosen
        The backend being built.
    options
        The ``backend_options`` setting.
    specs
        Registered backend name -> its record (``options``, ``passthrough``
        and ``check`` attributes as on :class:`~sosbox.backends.base.BackendSpec`).

    Raises
    ------
    ConfigError
        A table for a backend that is not registered, a mix of both forms, or
        an invalid option in a validated table.
    """
    tables = check_tables(chosen, options, specs)
    if tables is None:
        return dict(options)
    delegate = DELEGATES.get(chosen)
    values = {**(tables.get(delegate, {}) if delegate else {}), **tables.get(chosen, {})}
    return _with_fallback_table(chosen, values, tables, specs)


def check_tables(
    chosen: str, options: Mapping[str, Any], specs: Mapping[str, Any]
) -> dict[str, Any] | None:
    """Validate the ``backend_options`` setting; its per-backend tables (None: the flat form).

    Each table of a registered backend, and the flat options of ``chosen``
    (when it is registered), is checked against that backend's declared
    options (undeclared keys are refused unless it has ``passthrough``) and
    by its ``check(options)``, when it has one, which checks the keys it
    forwards; a table's ``fallback_options`` is checked as the table of the
    backend its ``fallback`` names.

    Raises
    ------
    ConfigError
        As :func:`options_for`.
    """
    tables = {key: value for key, value in options.items() if key in specs}
    if not tables:
        _refuse_unregistered(chosen, options, specs)
        if chosen in specs:
            _check_table(chosen, options, specs)
        return None
    flat = sorted(str(key) for key in options if key not in specs)
    if flat:
        stray = [k for k in flat if isinstance(options[k], Mapping)]
        if stray:
            raise ConfigError(_unregistered_message(stray, specs))
        raise ConfigError(
            f"backend_options: {', '.join(flat)} must go in a backend's table "
            f"([backend_options.{chosen}]) next to the tables of {', '.join(sorted(tables))}"
        )
    for name, table in tables.items():
        if not isinstance(table, Mapping):
            raise ConfigError(f"backend_options.{name} must be a table of option = value")
        _check_table(name, table, specs)
    return tables


def _check_table(name: str, table: Mapping[str, Any], specs: Mapping[str, Any]) -> None:
    """One backend's options: declared ones by type, the others by its ``check``."""
    spec = specs[name]
    declared = getattr(spec, "options", None)
    if declared is not None:
        values, _ = validate_options(name, declared, table, bool(getattr(spec, "passthrough", "")))
        fallback, nested = values.get("fallback"), table.get("fallback_options")
        if isinstance(fallback, str) and fallback in specs and isinstance(nested, Mapping):
            try:
                _check_table(fallback, nested, specs)
            except ConfigError as exc:
                raise ConfigError(f"backend {name!r}: fallback_options: {exc}") from None
    check = getattr(spec, "check", None)
    if callable(check):
        check(table)


def _with_fallback_table(
    chosen: str, values: dict[str, Any], tables: Mapping[str, Any], specs: Mapping[str, Any]
) -> dict[str, Any]:
    """``values`` with the fallback's own table as ``fallback_options`` (when not set)."""
    declared = {spec.name: spec for spec in getattr(specs[chosen], "options", None) or ()}
    if "fallback" not in declared or "fallback_options" not in declared:
        return values
    fallback = values.get("fallback", declared["fallback"].default)
    if isinstance(fallback, str) and fallback in tables and "fallback_options" not in values:
        values["fallback_options"] = dict(tables[fallback])
    return values


def _refuse_unregistered(chosen: str, options: Mapping[str, Any], specs: Mapping[str, Any]) -> None:
    """Flat options: a table that is no table-valued option of ``chosen`` names a backend."""
    declared = getattr(specs.get(chosen), "options", None)
    if declared is None:
        return  # undeclared options: the factory decides
    tables = {spec.name for spec in declared if spec.type is Mapping}
    stray = sorted(str(k) for k, v in options.items() if isinstance(v, Mapping) and k not in tables)
    if stray:
        raise ConfigError(_unregistered_message(stray, specs))


def _unregistered_message(names: list[str], specs: Mapping[str, Any]) -> str:
    listed = ", ".join(f"[backend_options.{n}]" for n in names)
    head = f"backend_options: {listed}: no backend of that name is registered"
    return unknown_name(head, names[0], specs, f"registered backends: {', '.join(sorted(specs))}")
