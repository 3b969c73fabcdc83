"""The Python entry point: ``sosbox.search(family, parameters, box, **settings)``.

A search split into subtrees for several processes: :func:`split_search`,
:func:`search_piece` per piece, :func:`finish_split`; or :func:`search_split`
with an executor.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np

from sosbox.backends.base import Backend, build_backend
from sosbox.backends.options import check_tables, options_for
from sosbox.core.box import Box
from sosbox.core.settings import Settings
from sosbox.core.template import FamilyTemplate
from sosbox.engine import subtree
from sosbox.engine.progress import ProgressCallback
from sosbox.engine.result import SearchResult
from sosbox.engine.search import branch_and_prune
from sosbox.engine.subtree import BOXES_PER_PIECE, SubtreePiece, SubtreeSplit
from sosbox.errors import ConfigError
from sosbox.plugins.manager import Registry, get_registry
from sosbox.splitting.strategies import SplitStrategy

__all__ = [
    "as_box",
    "check_backend_options",
    "finish_split",
    "resolve_family",
    "search",
    "search_piece",
    "search_split",
    "split_search",
]


def resolve_family(family: Any, registry: Registry | None = None) -> FamilyTemplate:
    """A :class:`FamilyTemplate` from a template, a sympy family or a registered name."""
    if isinstance(family, FamilyTemplate):
        return family
    template = getattr(family, "template", None)
    if isinstance(template, FamilyTemplate):
        return template
    if isinstance(family, str):
        return (registry or get_registry()).families.get(family).build()  # type: ignore[no-any-return]
    raise ConfigError(f"not a constraint family: {family!r}")


def as_box(box: Box | Sequence[Sequence[float]] | Any) -> Box:
    """A :class:`Box` from a Box or a ``(lo, hi)`` pair of corners."""
    if isinstance(box, Box):
        return box
    try:
        lo, hi = box
        return Box.from_bounds(np.ravel(lo).tolist(), np.ravel(hi).tolist())
    except (TypeError, ValueError):
        raise ConfigError(f"box must be a Box or a (lo, hi) pair, got {box!r}") from None


def search(
    family: Any,
    parameters: Any,
    box: Any,
    *,
    settings: Settings | None = None,
    registry: Registry | None = None,
    progress: ProgressCallback | None = None,
    **overrides: Any,
) -> SearchResult:
    """Find the boxes consistent with all but a tolerated fraction of the measurements.

    Parameters
    ----------
    family
        A :class:`~sosbox.symbolic.ConstraintFamily` (or
        :class:`~sosbox.symbolic.QuadraticConstraint`), its numeric template,
        or the name of a registered family.
    parameters
        ``(N, p)`` array, one row of measurement parameters per measurement.
    box
        Initial box: a :class:`~sosbox.core.box.Box` or ``(lo, hi)``.
    settings
        Base settings (default :class:`~sosbox.core.settings.Settings()`).
    registry
        Where backend and split names are looked up (default: all plugins).
    progress
        Optional ``callback(report)``, called after each level of the search
        with a :class:`~sosbox.engine.progress.LevelReport` (level, boxes
        alive, leaves by kind, tests, solves, elapsed).
    **overrides
        Any :class:`~sosbox.core.settings.Settings` field, e.g. ``backend="scs"``,
        ``outlier_fraction=0.1``, ``min_size=1e-3``.

    Returns
    -------
    SearchResult
        Leaves, clusters (best first), counters and the settings used.
    """
    template, resolved, reg = _prepared(family, settings, registry, overrides, "search()")
    backend = make_backend(template, resolved, reg)
    split, fallback = _strategies(resolved, reg)
    return branch_and_prune(
        template, parameters, as_box(box), backend, split, fallback, resolved, progress=progress
    )


def split_search(
    family: Any,
    parameters: Any,
    box: Any,
    pieces: int,
    *,
    boxes_per_piece: int = BOXES_PER_PIECE,
    settings: Settings | None = None,
    registry: Registry | None = None,
    progress: ProgressCallback | None = None,
    **overrides: Any,
) -> SubtreeSplit:
    """The first levels of :func:`search`, and its open boxes dealt out to ``pieces`` subtrees.

    The levels run until the frontier holds ``pieces * boxes_per_piece``
    boxes (see :mod:`sosbox.engine.subtree`).  Each
    :class:`~sosbox.engine.subtree.SubtreePiece` pickles with the standard
    library and can be searched in another process by :func:`search_piece`;
    :func:`finish_split` merges the results into the result of
    :func:`search`.  Arguments are those of :func:`search`.
    """
    template, resolved, reg = _prepared(family, settings, registry, overrides, "split_search()")
    backend = make_backend(template, resolved, reg)
    split, fallback = _strategies(resolved, reg)
    return subtree.split_search(
        template,
        parameters,
        as_box(box),
        backend,
        split,
        fallback,
        resolved,
        pieces,
        boxes_per_piece,
        progress,
    )


def search_piece(
    piece: SubtreePiece,
    family: Any,
    parameters: Any,
    *,
    settings: Settings | None = None,
    registry: Registry | None = None,
    progress: ProgressCallback | None = None,
    **overrides: Any,
) -> SearchResult:
    """Search one piece of :func:`split_search` to the end, for :func:`finish_split`.

    ``family``, ``parameters`` and the settings must be those of the split;
    the backend is built here (a fresh one per piece).
    """
    template, resolved, reg = _prepared(family, settings, registry, overrides, "search_piece()")
    backend = make_backend(template, resolved, reg)
    split, fallback = _strategies(resolved, reg)
    return subtree.search_piece(
        template, parameters, piece, backend, split, fallback, resolved, progress
    )


def finish_split(
    done: SubtreeSplit,
    results: Sequence[SearchResult],
    family: Any,
    parameters: Any,
    *,
    settings: Settings | None = None,
    registry: Registry | None = None,
    **overrides: Any,
) -> SearchResult:
    """Merge the prefix of ``done`` with the ``results`` of its pieces, then tighten once.

    With every piece searched to the end this is the result :func:`search`
    gives (:func:`sosbox.engine.subtree.finish`).  ``ValueError`` unless
    there is one result per piece.
    """
    if len(results) != len(done.pieces):
        raise ValueError(f"{len(done.pieces)} pieces but {len(results)} results")
    template, resolved, reg = _prepared(family, settings, registry, overrides, "finish_split()")
    backend = make_backend(template, resolved, reg)
    split, fallback = _strategies(resolved, reg)
    return subtree.finish(
        [done.prefix, *results],
        template,
        parameters,
        backend,
        split,
        fallback,
        resolved,
        done.deadline,
    )


def search_split(
    family: Any,
    parameters: Any,
    box: Any,
    pieces: int,
    *,
    executor: Executor | None = None,
    boxes_per_piece: int = BOXES_PER_PIECE,
    settings: Settings | None = None,
    registry: Registry | None = None,
    **overrides: Any,
) -> SearchResult:
    """:func:`search`, with its subtrees searched on ``executor`` (in this process if None).

    The same result as :func:`search` when no guard fires, apart from
    ``elapsed``: here the wall time of the whole call.  The pieces go to
    ``executor.submit(search_piece, piece, family, parameters, settings=...)``
    with ``family`` as given: for a process pool it must pickle, as a
    registered family's name does (templates hold compiled closures and do
    not).  Workers look families, backends and strategies up in their own
    plugins, not in ``registry``.
    """
    started = time.perf_counter()
    template, resolved, reg = _prepared(family, settings, registry, overrides, "search_split()")
    done = split_search(
        template,
        parameters,
        box,
        pieces,
        boxes_per_piece=boxes_per_piece,
        settings=resolved,
        registry=reg,
    )
    if executor is None:
        results = [
            search_piece(p, template, parameters, settings=resolved, registry=reg)
            for p in done.pieces
        ]
    else:
        theta = np.asarray(parameters, dtype=np.float64)
        futures = [
            executor.submit(search_piece, p, family, theta, settings=resolved) for p in done.pieces
        ]
        results = [f.result() for f in futures]
    result = finish_split(done, results, template, parameters, settings=resolved, registry=reg)
    result.elapsed = time.perf_counter() - started
    return result


def _prepared(
    family: Any,
    settings: Settings | None,
    registry: Registry | None,
    overrides: dict[str, Any],
    source: str,
) -> tuple[FamilyTemplate, Settings, Registry]:
    """The template, the settings with ``overrides`` applied and the registry of one search."""
    reg = registry or get_registry()
    resolved = (settings or Settings()).updated(overrides, source=source)
    template = resolve_family(family, reg)
    if resolved.verify == "exact" and not template.exact_available:
        raise ConfigError(
            f"verify = 'exact' needs family {template.name!r} to be polynomial in its parameters"
        )
    return template, resolved, reg


def _strategies(
    settings: Settings, registry: Registry
) -> tuple[SplitStrategy, SplitStrategy | None]:
    """The primary and fallback split strategies ``settings`` name."""
    split = registry.splits.get(settings.split)
    fallback = registry.splits.get(settings.fallback_split) if settings.fallback_split else None
    return split, fallback


def make_backend(
    template: FamilyTemplate, settings: Settings, registry: Registry | None = None
) -> Backend:
    """Build the backend named in ``settings`` for ``template``.

    Backends it builds by name (``batched``'s fallback) are looked up in the
    same ``registry``.  The options are those of ``settings.backend`` in
    ``settings.backend_options`` (one table per backend, or the backend's own
    options: :func:`~sosbox.backends.options.options_for`).  A factory that raises anything but a
    :class:`~sosbox.errors.SosboxError`, or returns an object without a
    ``decide`` method, is a :class:`~sosbox.errors.BackendError` naming the
    backend (see :func:`~sosbox.backends.base.build_backend`).
    """
    backends = (registry or get_registry()).backends
    spec = backends.get(settings.backend)
    options = options_for(settings.backend, settings.backend_options, backends.records)
    return build_backend(spec, template, options, backends)


def check_backend_options(settings: Settings, registry: Registry | None = None) -> None:
    """Validate ``settings.backend_options`` as a search would, before any search.

    Every ``[backend_options.NAME]`` table of a registered backend (used by
    the search or not), or the flat options of ``settings.backend``, is
    checked (:func:`~sosbox.backends.options.check_tables`).  An unknown
    ``settings.backend`` is left to the search (or to the caller) to name.

    Raises
    ------
    ConfigError
        A table of an unregistered backend, or an invalid option.
    """
    backends = (registry or get_registry()).backends
    check_tables(settings.backend, settings.backend_options, backends.records)


def split_strategy(name: str, registry: Registry | None = None) -> SplitStrategy:
    """The registered split strategy called ``name``."""
    return (registry or get_registry()).splits.get(name)  # type: ignore[no-any-return]
