"""Backends decide batches of positivity problems ``p > 0 on [-1, 1]^n``."""

from sosbox.backends.base import (
    Backend,
    BackendBase,
    BackendFactory,
    BackendResolver,
    BackendSpec,
)
from sosbox.backends.options import OptionSpec, validate_options

__all__ = [
    "Backend",
    "BackendBase",
    "BackendFactory",
    "BackendResolver",
    "BackendSpec",
    "OptionSpec",
    "validate_options",
]
