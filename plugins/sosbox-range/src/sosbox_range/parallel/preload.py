"""Warm-up of the built-in pool's fork server: importing this module builds what a task needs.

The one module of the plugin whose import does work, on purpose: the fork
server of :func:`sosbox_range.parallel.workers.pool_context` imports it once, so each
beacon's process forks with the engine and the backends imported, the
installed plugins loaded and every range family's template built, instead of
paying for them per task.  Nothing else imports it.
"""

from __future__ import annotations

from sosbox.plugin_api import get_registry, search
from sosbox_range.mapping.search import map_beacon
from sosbox_range.models.range_models import DIMS
from sosbox_range.models.registry import MODEL_CLASSES

__all__ = ["map_beacon", "search"]

get_registry()
for _model in MODEL_CLASSES:
    for _dim in DIMS:
        _model.template(_dim)
