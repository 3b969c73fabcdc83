"""The exceptions sosbox raises.

Every error a user can cause derives from :class:`SosboxError`, so callers can
catch one type; the command line turns any of them into one line on stderr and
exit status 2::

    SosboxError
    ├── ConfigError      invalid setting, option value or initial box
    ├── DataError        unreadable or malformed input data
    ├── PluginError      unknown name, duplicate registration, broken plugin
    ├── SymbolicError    an expression that is not a valid quadratic constraint
    └── BackendError     a solver that is missing or broken
"""

from __future__ import annotations

__all__ = [
    "BackendError",
    "ConfigError",
    "DataError",
    "PluginError",
    "SosboxError",
    "SymbolicError",
]


class SosboxError(Exception):
    """Root of every error sosbox raises on purpose."""


class ConfigError(SosboxError):
    """A setting, option or initial box is invalid."""


class DataError(SosboxError):
    """Input data cannot be read or does not have the expected form."""


class PluginError(SosboxError):
    """A plugin name is unknown, registered twice, or its plugin is broken."""


class SymbolicError(SosboxError):
    """An expression cannot be turned into a quadratic constraint template."""


class BackendError(SosboxError):
    """A solver backend is missing or broken (not: a solve that failed)."""
