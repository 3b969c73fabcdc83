"""Build the plugin manager and the name registry from it.

Nothing happens at import time: :func:`build_plugin_manager` registers the
built-ins and loads the ``sosbox`` entry points when it is called, and
:func:`get_registry` caches one registry per process and configuration.
Entry points are discovered and loaded once per process and configuration:
a registry with ``extra`` plugins (the command line's) reuses the plugins the
registry without them loaded.

Entry-point plugins are isolated from each other: one that cannot be
imported, whose hook raises or returns something other than a list of named
records is skipped with a :class:`PluginWarning` naming its distribution and
entry point, and everything else works.  A name registered by two entry-point
plugins is a conflict only the user can resolve: the name is listed but
unusable (using it raises :class:`~sosbox.errors.PluginError` naming both)
until one plugin is disabled.  A plugin cannot take a built-in's name (it is
skipped for that name, with a warning).  Objects registered in code (the
built-ins, ``extra``) are the caller's own: their failures and clashes raise
:class:`~sosbox.errors.PluginError` at once.

Environment: ``SOSBOX_DISABLE_PLUGIN_AUTOLOAD`` (non-empty, not ``0``) loads
no entry-point plugin; ``SOSBOX_DISABLE_PLUGINS`` lists entry-point or
distribution names (comma or space separated) not to load.
"""

from __future__ import annotations

import importlib.metadata
import os
import re
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Generic, TypeVar

import pluggy

from sosbox.core.suggest import unknown_name
from sosbox.errors import PluginError
from sosbox.plugins import hookspecs

__all__ = [
    "AUTOLOAD_ENV",
    "DISABLE_ENV",
    "EntryPointPlugin",
    "PluginManager",
    "PluginWarning",
    "Registry",
    "build_plugin_manager",
    "clear_registry_cache",
    "disabled_plugins",
    "get_registry",
]

T = TypeVar("T")
BUILTIN = "sosbox (built-in)"
#: Plugins registered under a name with this prefix are listed as part of sosbox.
BUILTIN_PREFIX = "sosbox (built-in"
AUTOLOAD_ENV = "SOSBOX_DISABLE_PLUGIN_AUTOLOAD"
DISABLE_ENV = "SOSBOX_DISABLE_PLUGINS"
#: Each hook with the callable attributes its records must have.
HOOKS = {
    "sosbox_constraint_families": ("constraint family", ("build",)),
    "sosbox_backends": ("backend", ("factory",)),
    "sosbox_split_strategies": ("split strategy", ("split",)),
    "sosbox_cli_commands": ("command", ("configure", "run")),
}


class PluginWarning(UserWarning):
    """An entry-point plugin (or one of its records) was skipped: it is broken or clashes."""


@dataclass(frozen=True)
class EntryPointPlugin:
    """Where an entry-point plugin comes from."""

    entry_point: str
    distribution: str
    version: str

    @classmethod
    def of(cls, ep: importlib.metadata.EntryPoint) -> EntryPointPlugin:
        dist = ep.dist
        if dist is None:
            return cls(ep.name, "unknown distribution", "")
        try:
            name = dist.metadata["Name"] or "unnamed distribution"
        except KeyError:  # Python >= 3.12 for a METADATA without Name
            name = "unnamed distribution"
        return cls(ep.name, name, dist.version)

    def label(self) -> str:
        """``"dist 1.0 (entry point 'name')"``."""
        version = f" {self.version}" if self.version else ""
        return f"{self.distribution}{version} (entry point {self.entry_point!r})"

    def names(self) -> set[str]:
        """The names that disable it."""
        return {_normal(self.entry_point), _normal(self.distribution)}


class PluginManager(pluggy.PluginManager):
    """pluggy's manager, remembering where each entry-point plugin came from."""

    def __init__(self) -> None:
        super().__init__(hookspecs.PROJECT)
        self.entry_points: dict[str, EntryPointPlugin] = {}


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _skip(info: EntryPointPlugin, reason: str) -> None:
    first_line = (reason.strip().splitlines() or [""])[0]
    hint = f"disable it with --disable-plugin {info.entry_point} or {DISABLE_ENV}"
    warnings.warn(
        PluginWarning(f"skipped plugin {info.label()}: {first_line} ({hint})"), stacklevel=3
    )


def disabled_plugins(names: Iterable[str] = ()) -> frozenset[str]:
    """Normalised plugin names to skip: ``names`` and those of ``SOSBOX_DISABLE_PLUGINS``."""
    listed = re.split(r"[,\s]+", os.environ.get(DISABLE_ENV, ""))
    return frozenset(_normal(n) for n in (*listed, *names) if n.strip())


def _autoload() -> bool:
    return os.environ.get(AUTOLOAD_ENV, "").strip() in ("", "0")


def _load_entry_points(pm: PluginManager, disabled: frozenset[str]) -> None:
    """Register each ``sosbox`` entry point that is not disabled and can be loaded."""
    for ep in importlib.metadata.entry_points(group=hookspecs.PROJECT):
        info = EntryPointPlugin.of(ep)
        if info.names() & disabled:
            continue
        if ep.name in pm.entry_points or pm.has_plugin(ep.name):
            other = pm.entry_points.get(ep.name)
            _skip(info, f"its entry-point name is taken by {other.label() if other else 'sosbox'}")
            continue
        try:
            plugin = ep.load()
        except Exception as exc:
            _skip(info, f"cannot import {ep.value!r}: {type(exc).__name__}: {exc}")
            continue
        try:
            pm.register(plugin, name=ep.name)
        except Exception as exc:
            _skip(info, f"cannot register {ep.value!r}: {exc}")
            continue
        pm.entry_points[ep.name] = info


def _register_loaded(pm: PluginManager, source: pluggy.PluginManager) -> None:
    """Register the entry-point plugins ``source`` loaded (and still holds) in ``pm``."""
    entry_points: dict[str, EntryPointPlugin] = getattr(source, "entry_points", {})
    for name, info in entry_points.items():
        plugin = source.get_plugin(name)
        if plugin is not None:  # None: skipped as broken when its registry was built
            pm.register(plugin, name=name)
            pm.entry_points[name] = info


def build_plugin_manager(
    load_entry_points: bool | None = None,
    extra: Iterable[object] = (),
    disable: Iterable[str] = (),
    loaded_from: pluggy.PluginManager | None = None,
) -> PluginManager:
    """A plugin manager with the built-ins, the entry-point plugins and ``extra`` objects.

    Parameters
    ----------
    load_entry_points
        Load the ``sosbox`` entry points (default: unless ``SOSBOX_DISABLE_PLUGIN_AUTOLOAD``).
    extra
        Plugin objects registered after the entry points (named by ``PLUGIN_NAME``).
    disable
        Entry-point or distribution names not to load, besides ``SOSBOX_DISABLE_PLUGINS``.
    loaded_from
        Instead of discovering entry points, register those this manager loaded
        (and did not drop as broken); ``load_entry_points`` and ``disable`` are then unused.
    """
    from sosbox.plugins import builtins

    pm = PluginManager()
    pm.add_hookspecs(hookspecs)
    pm.register(builtins, name=BUILTIN)
    if loaded_from is not None:
        _register_loaded(pm, loaded_from)
    elif _autoload() if load_entry_points is None else load_entry_points:
        _load_entry_points(pm, disabled_plugins(disable))
    for obj in extra:
        pm.register(obj, name=getattr(obj, "PLUGIN_NAME", None))
    return pm


@dataclass
class NameTable(Generic[T]):
    """Records of one kind by name, with the plugin each came from.

    ``conflicts`` holds the names two entry-point plugins registered, with
    both origins: they are listed but :meth:`get` refuses them.
    """

    kind: str
    records: dict[str, T] = field(default_factory=dict)
    origins: dict[str, str] = field(default_factory=dict)
    conflicts: dict[str, list[str]] = field(default_factory=dict)

    def add(self, name: str, record: T, origin: str) -> None:
        if name in self.records:
            raise PluginError(
                f"{self.kind} {name!r} is registered twice: by {self.origins[name]} and by {origin}"
            )
        self.records[name] = record
        self.origins[name] = origin

    def get(self, name: str) -> T:
        if name in self.conflicts:
            raise PluginError(
                f"{self.kind} {name!r} is registered by {' and by '.join(self.conflicts[name])}; "
                f"disable all but one (--disable-plugin NAME or {DISABLE_ENV})"
            )
        try:
            return self.records[name]
        except KeyError:
            available = ", ".join(sorted(self.records)) or "none"
            head, rest = f"unknown {self.kind} {name!r}", f"available: {available}"
            raise PluginError(unknown_name(head, name, self.records, rest)) from None

    def names(self) -> list[str]:
        return sorted(self.records)

    def __contains__(self, name: object) -> bool:
        """Whether ``name`` is registered (usable or in conflict)."""
        return name in self.records or name in self.conflicts


#: What one plugin's hooks returned (or the error they raised), by hook name.
Contribution = dict[str, Any]


class Registry:
    """Every constraint family, backend, split strategy and CLI command registered."""

    def __init__(self, pm: pluggy.PluginManager) -> None:
        self.plugin_manager = pm
        self.families: NameTable[Any] = NameTable("constraint family")
        self.backends: NameTable[Any] = NameTable("backend")
        self.splits: NameTable[Any] = NameTable("split strategy")
        self.commands: NameTable[Any] = NameTable("command")
        tables = (self.families, self.backends, self.splits, self.commands)
        self._tables = dict(zip(HOOKS, tables, strict=True))
        self._loaded: set[str] = set()
        contributions = self._contributions()
        for name, contribution in contributions.items():
            if name not in self._entry_points:
                origin = self._origin(name)
                _check(contribution, f"{origin}: ")
                self._add(contribution, origin)
        for name, contribution in contributions.items():
            if name in self._entry_points:
                self._add_entry_point(name, contribution)

    @property
    def _entry_points(self) -> dict[str, EntryPointPlugin]:
        return getattr(self.plugin_manager, "entry_points", {})

    def _contributions(self) -> dict[str, Contribution]:
        """Each plugin's records, in registration order.

        A code-registered plugin whose hook raises raises PluginError; an
        entry-point plugin's error is kept, to skip that plugin.
        """
        contributions: dict[str, Contribution] = {
            name: {} for name, plugin in self.plugin_manager.list_name_plugin() if plugin
        }
        for hook_name in HOOKS:
            hook = getattr(self.plugin_manager.hook, hook_name)
            for impl in reversed(hook.get_hookimpls()):
                function: Callable[[], Any] = impl.function
                try:
                    records = function()
                except Exception as exc:
                    records = PluginError(f"{hook_name} raised {type(exc).__name__}: {exc}")
                    if impl.plugin_name not in self._entry_points:
                        origin = self._origin(impl.plugin_name)
                        raise PluginError(f"{origin} failed in {hook_name}: {exc}") from None
                contributions[impl.plugin_name][hook_name] = records
        return contributions

    def _add(self, contribution: Contribution, origin: str) -> None:
        for hook, records in contribution.items():
            for record in records:
                self._tables[hook].add(record.name, record, origin)

    def _add_entry_point(self, name: str, contribution: Contribution) -> None:
        """Add an entry-point plugin's records, or skip it (with a warning) if it is broken."""
        info = self._entry_points[name]
        try:
            _check(contribution)
        except PluginError as exc:
            _skip(info, str(exc))
            self.plugin_manager.unregister(name=name)
            return
        origin = info.label()
        self._loaded.add(origin)
        for hook, records in contribution.items():
            table = self._tables[hook]
            for record in records:
                if record.name in table.conflicts:
                    table.conflicts[record.name].append(origin)
                elif record.name not in table.records:
                    table.add(record.name, record, origin)
                elif table.origins[record.name] in self._loaded:
                    _conflict(table, record.name, origin)
                else:
                    taken = table.origins[record.name]
                    _skip(info, f"its {table.kind} {record.name!r} is taken by {taken}")

    def _origin(self, plugin_name: str) -> str:
        if plugin_name in self._entry_points:
            return self._entry_points[plugin_name].label()
        plugin = self.plugin_manager.get_plugin(plugin_name)
        for dist_plugin, dist in self.plugin_manager.list_plugin_distinfo():
            if dist_plugin is plugin:
                return f"{dist.project_name} {dist.version} (entry point {plugin_name!r})"
        return plugin_name if plugin_name.startswith(BUILTIN_PREFIX) else f"plugin {plugin_name!r}"

    def describe(self) -> list[tuple[str, str, str, str]]:
        """``(kind, name, origin, description)`` for everything registered, sorted.

        A name in conflict is listed once with all its origins.
        """
        rows = []
        for table in (self.families, self.backends, self.splits, self.commands):
            for name in sorted([*table.records, *table.conflicts]):
                if name in table.conflicts:
                    rows.append((table.kind, name, " | ".join(table.conflicts[name]), _CONFLICT))
                    continue
                record = table.records[name]
                text = getattr(record, "description", "") or getattr(record, "help", "")
                rows.append((table.kind, name, table.origins[name], text))
        return rows


_CONFLICT = "unusable: registered by several plugins"


def _conflict(table: NameTable[Any], name: str, origin: str) -> None:
    """Move ``name`` to the conflicts of ``table`` (a second plugin registers it) and warn."""
    table.conflicts[name] = [table.origins.pop(name), origin]
    del table.records[name]
    warnings.warn(
        PluginWarning(
            f"{table.kind} {name!r} is registered by {' and by '.join(table.conflicts[name])}: "
            f"it cannot be used until one is disabled (--disable-plugin NAME or {DISABLE_ENV})"
        ),
        stacklevel=4,
    )


def _check(contribution: Contribution, where: str = "") -> None:
    """Raise PluginError unless every hook returned a list of named records of its kind."""
    for hook, records in list(contribution.items()):
        if isinstance(records, PluginError):
            raise records
        if records is None:
            records = []
        if not isinstance(records, list | tuple):
            raise PluginError(f"{where}{hook} returned {type(records).__name__}, not a list")
        kind, needed = HOOKS[hook]
        for record in records:
            name = getattr(record, "name", None)
            if not isinstance(name, str) or not name:
                raise PluginError(f"{where}{hook} returned a record without a name")
            missing = [a for a in needed if not callable(getattr(record, a, None))]
            if missing:
                raise PluginError(f"{where}{hook}: {kind} {name!r} lacks {', '.join(missing)}")
        contribution[hook] = list(records)


def get_registry(extra: tuple[object, ...] = (), disable: Iterable[str] = ()) -> Registry:
    """The process-wide registry (built on first use, entry points included).

    ``extra`` adds plugin objects of upper layers (the command line registers
    its own commands this way, through the same hook as third parties);
    ``disable`` names entry-point plugins (entry-point or distribution names)
    not to load, besides those of ``SOSBOX_DISABLE_PLUGINS``.  One registry is
    cached per ``extra`` and configuration (environment included); the
    entry points are discovered once per configuration, by the registry
    without ``extra``, whose plugins every registry with ``extra`` reuses.
    """
    return _cached_registry(extra, disabled_plugins(disable), _autoload())


@cache
def _cached_registry(
    extra: tuple[object, ...], disabled: frozenset[str], autoload: bool
) -> Registry:
    if extra and autoload:
        base = _cached_registry((), disabled, autoload).plugin_manager
        return Registry(build_plugin_manager(extra=extra, loaded_from=base))
    return Registry(build_plugin_manager(load_entry_points=autoload, extra=extra, disable=disabled))


def clear_registry_cache() -> None:
    """Forget the cached registries (after installing or removing a plugin in-process)."""
    _cached_registry.cache_clear()
