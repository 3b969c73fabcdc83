"""The Python entry point: ``sosbox.search(family, parameters, box, **settings)``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sosbox.backends.base import Backend, build_backend
from sosbox.backends.options import options_for
from sosbox.core.box import Box
from sosbox.core.settings import Settings
from sosbox.core.template import FamilyTemplate
from sosbox.engine.result import SearchResult
from sosbox.engine.search import ProgressCallback, branch_and_prune
from sosbox.errors import ConfigError
from sosbox.plugins.manager import Registry, get_registry
from sosbox.splitting.strategies import SplitStrategy

__all__ = ["as_box", "resolve_family", "search"]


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
        Optional ``callback(level, frontier_size)``.
    **overrides
        Any :class:`~sosbox.core.settings.Settings` field, e.g. ``backend="scs"``,
        ``outlier_fraction=0.1``, ``min_size=1e-3``.

    Returns
    -------
    SearchResult
        Leaves, clusters (best first), counters and the settings used.
    """
    reg = registry or get_registry()
    resolved = (settings or Settings()).updated(overrides, source="search()")
    template = resolve_family(family, reg)
    if resolved.verify == "exact" and not template.exact_available:
        raise ConfigError(
            f"verify = 'exact' needs family {template.name!r} to be polynomial in its parameters"
        )
    backend = make_backend(template, resolved, reg)
    split = reg.splits.get(resolved.split)
    fallback = reg.splits.get(resolved.fallback_split) if resolved.fallback_split else None
    return branch_and_prune(
        template, parameters, as_box(box), backend, split, fallback, resolved, progress=progress
    )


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
    return build_backend(spec, template, options, backends.get)


def split_strategy(name: str, registry: Registry | None = None) -> SplitStrategy:
    """The registered split strategy called ``name``."""
    return (registry or get_registry()).splits.get(name)  # type: ignore[no-any-return]
