"""Build the plugin manager and the name registry from it.

Nothing happens at import time: :func:`build_plugin_manager` registers the
built-ins and loads the ``sosbox`` entry points when it is called, and
:func:`get_registry` caches one registry per process.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Generic, TypeVar

import pluggy

from sosbox.errors import PluginError
from sosbox.plugins import hookspecs

__all__ = ["Registry", "build_plugin_manager", "get_registry"]

T = TypeVar("T")
BUILTIN = "sosbox (built-in)"
#: Plugins registered under a name with this prefix are listed as part of sosbox.
BUILTIN_PREFIX = "sosbox (built-in"


def build_plugin_manager(
    load_entry_points: bool = True, extra: Iterable[object] = ()
) -> pluggy.PluginManager:
    """A plugin manager with the built-ins, the entry-point plugins and ``extra`` objects."""
    from sosbox.plugins import builtins

    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    pm.register(builtins, name=BUILTIN)
    if load_entry_points:
        try:
            pm.load_setuptools_entrypoints(hookspecs.PROJECT)
        except Exception as exc:
            raise PluginError(f"a 'sosbox' entry-point plugin failed to load: {exc}") from None
    for obj in extra:
        pm.register(obj, name=getattr(obj, "PLUGIN_NAME", None))
    return pm


@dataclass
class NameTable(Generic[T]):
    """Records of one kind by name, with the plugin each came from."""

    kind: str
    records: dict[str, T] = field(default_factory=dict)
    origins: dict[str, str] = field(default_factory=dict)

    def add(self, name: str, record: T, origin: str) -> None:
        if name in self.records:
            raise PluginError(
                f"{self.kind} {name!r} is registered twice: by {self.origins[name]} and by {origin}"
            )
        self.records[name] = record
        self.origins[name] = origin

    def get(self, name: str) -> T:
        try:
            return self.records[name]
        except KeyError:
            available = ", ".join(sorted(self.records)) or "none"
            raise PluginError(f"unknown {self.kind} {name!r}; available: {available}") from None

    def names(self) -> list[str]:
        return sorted(self.records)


class Registry:
    """Every constraint family, backend, split strategy and CLI command registered."""

    def __init__(self, pm: pluggy.PluginManager) -> None:
        self.plugin_manager = pm
        self.families: NameTable[Any] = NameTable("constraint family")
        self.backends: NameTable[Any] = NameTable("backend")
        self.splits: NameTable[Any] = NameTable("split strategy")
        self.commands: NameTable[Any] = NameTable("command")
        self._collect("sosbox_constraint_families", self.families)
        self._collect("sosbox_backends", self.backends)
        self._collect("sosbox_split_strategies", self.splits)
        self._collect("sosbox_cli_commands", self.commands)

    def _collect(self, hook_name: str, table: NameTable[Any]) -> None:
        hook = getattr(self.plugin_manager.hook, hook_name)
        # Call each implementation on its own to know where every record came from.
        for impl in reversed(hook.get_hookimpls()):
            origin = self._origin(impl.plugin_name, impl.plugin)
            function: Callable[[], Any] = impl.function
            try:
                records = function() or []
            except Exception as exc:
                raise PluginError(f"plugin {origin} failed in {hook_name}: {exc}") from None
            for record in records:
                name = getattr(record, "name", None)
                if not isinstance(name, str) or not name:
                    raise PluginError(
                        f"plugin {origin}: {hook_name} returned a record without a name"
                    )
                table.add(name, record, origin)

    def _origin(self, plugin_name: str, plugin: object) -> str:
        for dist_plugin, dist in self.plugin_manager.list_plugin_distinfo():
            if dist_plugin is plugin:
                return f"{dist.project_name} {dist.version} (entry point {plugin_name!r})"
        return plugin_name if plugin_name.startswith(BUILTIN_PREFIX) else f"plugin {plugin_name!r}"

    def describe(self) -> list[tuple[str, str, str, str]]:
        """``(kind, name, origin, description)`` for everything registered, sorted."""
        rows = []
        for table in (self.families, self.backends, self.splits, self.commands):
            for name in table.names():
                record = table.records[name]
                text = getattr(record, "description", "") or getattr(record, "help", "")
                rows.append((table.kind, name, table.origins[name], text))
        return rows


@cache
def get_registry(extra: tuple[object, ...] = ()) -> Registry:
    """The process-wide registry (built on first use, entry points included).

    ``extra`` adds plugin objects of upper layers (the command line registers
    its own commands this way, through the same hook as third parties).
    """
    return Registry(build_plugin_manager(extra=extra))
