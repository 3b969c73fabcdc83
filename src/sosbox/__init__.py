"""sosbox: guaranteed boxes from sum-of-squares certificates.

The names below are imported lazily (PEP 562), so ``import sosbox`` loads
neither sympy nor any solver.  ``polynomial_family`` builds a numeric template
from coefficient tables (no sympy); ``template_module`` writes such tables,
derived by sympy, as Python source for a plugin to commit.
"""

from __future__ import annotations

import logging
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
    from sosbox.api import search
    from sosbox.backends.base import BackendSpec
    from sosbox.core.box import Box
    from sosbox.core.certificate import Certificate, verify_certificate
    from sosbox.core.decisions import Decisions, Status
    from sosbox.core.point_check import PointCheck
    from sosbox.core.polynomial import polynomial_family
    from sosbox.core.settings import Settings
    from sosbox.core.template import FamilyTemplate, GramTemplate
    from sosbox.engine.result import Cluster, SearchResult
    from sosbox.plugins.hookspecs import hookimpl
    from sosbox.plugins.records import CliCommand, ConstraintFamilySpec
    from sosbox.splitting.strategies import SplitStrategy
    from sosbox.symbolic.pregenerate import template_module
    from sosbox.symbolic.quadratic import ConstraintFamily, QuadraticConstraint

__version__ = "0.1.0"

_LAZY = {
    "search": "sosbox.api",
    "BackendSpec": "sosbox.backends.base",
    "Box": "sosbox.core.box",
    "Certificate": "sosbox.core.certificate",
    "verify_certificate": "sosbox.core.certificate",
    "Decisions": "sosbox.core.decisions",
    "Status": "sosbox.core.decisions",
    "polynomial_family": "sosbox.core.polynomial",
    "PointCheck": "sosbox.core.point_check",
    "Settings": "sosbox.core.settings",
    "FamilyTemplate": "sosbox.core.template",
    "GramTemplate": "sosbox.core.template",
    "Cluster": "sosbox.engine.result",
    "SearchResult": "sosbox.engine.result",
    "hookimpl": "sosbox.plugins.hookspecs",
    "CliCommand": "sosbox.plugins.records",
    "ConstraintFamilySpec": "sosbox.plugins.records",
    "SplitStrategy": "sosbox.splitting.strategies",
    "ConstraintFamily": "sosbox.symbolic.quadratic",
    "QuadraticConstraint": "sosbox.symbolic.quadratic",
    "template_module": "sosbox.symbolic.pregenerate",
}

__all__ = [
    "BackendError",
    "BackendSpec",
    "Box",
    "Certificate",
    "CliCommand",
    "Cluster",
    "ConfigError",
    "ConstraintFamily",
    "ConstraintFamilySpec",
    "DataError",
    "Decisions",
    "FamilyTemplate",
    "GramTemplate",
    "PluginError",
    "PointCheck",
    "QuadraticConstraint",
    "SearchResult",
    "Settings",
    "SosboxError",
    "SplitStrategy",
    "Status",
    "SymbolicError",
    "__version__",
    "hookimpl",
    "polynomial_family",
    "search",
    "template_module",
    "verify_certificate",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, sorted(__all__))

# A library leaves logging to the application: records of the ``sosbox`` loggers
# go nowhere (not to Python's last-resort stderr handler) until one configures it.
logging.getLogger(__name__).addHandler(logging.NullHandler())
