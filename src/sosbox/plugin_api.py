"""The plugin API: a plugin imports only sosbox.plugin_api (and sosbox itself).

This is the public surface for plugin authors; sosbox's internal modules
(``sosbox.cli.files``, ``sosbox.engine.result``, ...) may move.  Everything a
plugin needs is re-exported here, from where it lives::

    from sosbox.plugin_api import CliCommand, add_search_flags, hookimpl, settings_overrides

* hooks and records: :data:`hookimpl`, :class:`CliCommand`,
  :class:`ConstraintFamilySpec`, :class:`BackendSpec`, :class:`BackendBase` (a
  backend's declared capabilities), :class:`SplitStrategy`;
* families: :class:`QuadraticConstraint`, :class:`ConstraintFamily`,
  :class:`FamilyTemplate`, :class:`GramTemplate`, :class:`PointCheck` (what
  ``check_point`` returns);
* searching: :func:`search`, :func:`search_split` (one search split into
  subtrees on an executor), :func:`get_registry`, :class:`Settings`,
  :func:`load_toml`, :class:`SearchResult`, :class:`Cluster`,
  :class:`LeafKind` (the codes of ``SearchResult.leaf_kinds``),
  :data:`LEAF_KINDS`, :class:`StopReason`, :class:`Box`, :func:`points_in_boxes`;
* re-centring far from the origin: :func:`recentre` (giving a
  :class:`Recentred`), :func:`exact_origin`, :func:`shift_parameters`,
  :func:`shift_outward`;
* command lines: :func:`add_search_flags`, :func:`settings_overrides`,
  :func:`apply_overrides`, :data:`SEARCH_FLAGS`, :data:`FLAG_FOR`,
  :func:`float_flag` and :func:`int_flag` (strict argparse types),
  :func:`did_you_mean`, :func:`close_match` and :func:`unknown_name` (for a
  mistyped name);
* numbers (one vocabulary, :mod:`sosbox.core.numbers`): :func:`parse_float`,
  :func:`parse_int`, :func:`syntax_note`, :func:`real`, :func:`finite`,
  :func:`positive`, :func:`non_negative`, :func:`normal`, :func:`in_range`;
* checks before a search: :func:`check_backend_options` (every
  ``[backend_options.NAME]`` table), :func:`check_resolution` (a ``min_size``
  or ``min_width`` the box's floating-point resolution cannot reach);
* progress and logging: :class:`LevelReport` and :data:`ProgressCallback`
  (the search's per-level reports), :func:`add_verbosity_flags`,
  :func:`verbosity`, :func:`console`, :class:`ProgressDisplay`;
* files: :func:`read_records`, :func:`read_table`, :func:`parse_number`,
  :func:`check_writable`, :func:`check_distinct`, :data:`Writer`,
  :func:`write_together`, :func:`write_atomically`, :func:`prepare`,
  :func:`commit`, :func:`discard`, :func:`standard_output` (``-o -``), :func:`write_fully`;
* JSON: :func:`to_jsonable`, :func:`dumps`, :func:`json_bytes`;
* lazy re-exports of a plugin package: :func:`lazy_exports`;
* errors: :class:`SosboxError`, :class:`ConfigError`, :class:`DataError`,
  :class:`PluginError`, :class:`BackendError`, :class:`SymbolicError`.

Importing this module is light: the names are loaded on first use (PEP 562),
so ``import sosbox.plugin_api`` loads neither sympy, nor scipy, nor a solver,
nor matplotlib.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sosbox.errors import (
    BackendError,
    ConfigError,
    DataError,
    PluginError,
    SosboxError,
    SymbolicError,
)
from sosbox.lazy import lazy_exports

if TYPE_CHECKING:
    from sosbox.api import check_backend_options, make_backend, search, search_split
    from sosbox.backends.base import BackendBase, BackendSpec
    from sosbox.cli.files import (
        Writer,
        check_distinct,
        check_writable,
        commit,
        discard,
        parse_number,
        prepare,
        read_records,
        read_table,
        write_atomically,
        write_together,
    )
    from sosbox.cli.progress import ProgressDisplay, add_verbosity_flags, console, verbosity
    from sosbox.cli.search_flags import (
        FLAG_FOR,
        SEARCH_FLAGS,
        add_search_flags,
        apply_overrides,
        float_flag,
        int_flag,
        settings_overrides,
    )
    from sosbox.cli.streams import standard_output, write_fully
    from sosbox.core.box import Box, points_in_boxes
    from sosbox.core.numbers import (
        finite,
        in_range,
        non_negative,
        normal,
        parse_float,
        parse_int,
        positive,
        real,
        syntax_note,
    )
    from sosbox.core.point_check import PointCheck
    from sosbox.core.recentre import (
        Recentred,
        exact_origin,
        recentre,
        shift_outward,
        shift_parameters,
    )
    from sosbox.core.settings import Settings, load_toml
    from sosbox.core.suggest import close_match, did_you_mean, unknown_name
    from sosbox.core.template import FamilyTemplate, GramTemplate
    from sosbox.engine.progress import LevelReport, ProgressCallback
    from sosbox.engine.resolution import check_resolution
    from sosbox.engine.result import LEAF_KINDS, Cluster, LeafKind, SearchResult, StopReason
    from sosbox.jsonio import dumps, json_bytes, to_jsonable
    from sosbox.plugins.hookspecs import hookimpl
    from sosbox.plugins.manager import get_registry
    from sosbox.plugins.records import CliCommand, ConstraintFamilySpec
    from sosbox.splitting.strategies import SplitStrategy
    from sosbox.symbolic.quadratic import ConstraintFamily, QuadraticConstraint

#: Public name -> the module it lives in (imported on first access).
_LAZY = {
    "hookimpl": "sosbox.plugins.hookspecs",
    "CliCommand": "sosbox.plugins.records",
    "ConstraintFamilySpec": "sosbox.plugins.records",
    "BackendSpec": "sosbox.backends.base",
    "BackendBase": "sosbox.backends.base",
    "SplitStrategy": "sosbox.splitting.strategies",
    "QuadraticConstraint": "sosbox.symbolic.quadratic",
    "ConstraintFamily": "sosbox.symbolic.quadratic",
    "FamilyTemplate": "sosbox.core.template",
    "GramTemplate": "sosbox.core.template",
    "PointCheck": "sosbox.core.point_check",
    "Settings": "sosbox.core.settings",
    "load_toml": "sosbox.core.settings",
    "SearchResult": "sosbox.engine.result",
    "Cluster": "sosbox.engine.result",
    "LEAF_KINDS": "sosbox.engine.result",
    "LeafKind": "sosbox.engine.result",
    "StopReason": "sosbox.engine.result",
    "LevelReport": "sosbox.engine.progress",
    "ProgressCallback": "sosbox.engine.progress",
    "search": "sosbox.api",
    "search_split": "sosbox.api",
    "make_backend": "sosbox.api",
    "check_backend_options": "sosbox.api",
    "check_resolution": "sosbox.engine.resolution",
    "float_flag": "sosbox.cli.search_flags",
    "int_flag": "sosbox.cli.search_flags",
    "close_match": "sosbox.core.suggest",
    "did_you_mean": "sosbox.core.suggest",
    "unknown_name": "sosbox.core.suggest",
    "syntax_note": "sosbox.core.numbers",
    "parse_float": "sosbox.core.numbers",
    "parse_int": "sosbox.core.numbers",
    "real": "sosbox.core.numbers",
    "finite": "sosbox.core.numbers",
    "positive": "sosbox.core.numbers",
    "non_negative": "sosbox.core.numbers",
    "normal": "sosbox.core.numbers",
    "in_range": "sosbox.core.numbers",
    "get_registry": "sosbox.plugins.manager",
    "Box": "sosbox.core.box",
    "points_in_boxes": "sosbox.core.box",
    "exact_origin": "sosbox.core.recentre",
    "shift_parameters": "sosbox.core.recentre",
    "shift_outward": "sosbox.core.recentre",
    "recentre": "sosbox.core.recentre",
    "Recentred": "sosbox.core.recentre",
    "SEARCH_FLAGS": "sosbox.cli.search_flags",
    "add_search_flags": "sosbox.cli.search_flags",
    "settings_overrides": "sosbox.cli.search_flags",
    "apply_overrides": "sosbox.cli.search_flags",
    "FLAG_FOR": "sosbox.cli.search_flags",
    "ProgressDisplay": "sosbox.cli.progress",
    "add_verbosity_flags": "sosbox.cli.progress",
    "console": "sosbox.cli.progress",
    "verbosity": "sosbox.cli.progress",
    "read_records": "sosbox.cli.files",
    "parse_number": "sosbox.cli.files",
    "read_table": "sosbox.cli.files",
    "check_writable": "sosbox.cli.files",
    "check_distinct": "sosbox.cli.files",
    "Writer": "sosbox.cli.files",
    "write_together": "sosbox.cli.files",
    "write_atomically": "sosbox.cli.files",
    "prepare": "sosbox.cli.files",
    "commit": "sosbox.cli.files",
    "discard": "sosbox.cli.files",
    "standard_output": "sosbox.cli.streams",
    "write_fully": "sosbox.cli.streams",
    "to_jsonable": "sosbox.jsonio",
    "dumps": "sosbox.jsonio",
    "json_bytes": "sosbox.jsonio",
}

__all__ = [
    "FLAG_FOR",
    "LEAF_KINDS",
    "SEARCH_FLAGS",
    "BackendBase",
    "BackendError",
    "BackendSpec",
    "Box",
    "CliCommand",
    "Cluster",
    "ConfigError",
    "ConstraintFamily",
    "ConstraintFamilySpec",
    "DataError",
    "FamilyTemplate",
    "GramTemplate",
    "LeafKind",
    "LevelReport",
    "PluginError",
    "PointCheck",
    "ProgressCallback",
    "ProgressDisplay",
    "QuadraticConstraint",
    "Recentred",
    "SearchResult",
    "Settings",
    "SosboxError",
    "SplitStrategy",
    "StopReason",
    "SymbolicError",
    "Writer",
    "add_search_flags",
    "add_verbosity_flags",
    "apply_overrides",
    "check_backend_options",
    "check_distinct",
    "check_resolution",
    "check_writable",
    "close_match",
    "commit",
    "console",
    "did_you_mean",
    "discard",
    "dumps",
    "exact_origin",
    "finite",
    "float_flag",
    "get_registry",
    "hookimpl",
    "in_range",
    "int_flag",
    "json_bytes",
    "lazy_exports",
    "load_toml",
    "make_backend",
    "non_negative",
    "normal",
    "parse_float",
    "parse_int",
    "parse_number",
    "points_in_boxes",
    "positive",
    "prepare",
    "read_records",
    "read_table",
    "real",
    "recentre",
    "search",
    "search_split",
    "settings_overrides",
    "shift_outward",
    "shift_parameters",
    "standard_output",
    "syntax_note",
    "to_jsonable",
    "unknown_name",
    "verbosity",
    "write_atomically",
    "write_fully",
    "write_together",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, __all__, cache=globals())
