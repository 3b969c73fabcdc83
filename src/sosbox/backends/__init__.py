"""Backends decide batches of positivity problems ``p > 0 on [-1, 1]^n``."""

from sosbox.backends.base import Backend, BackendFactory, BackendSpec

__all__ = ["Backend", "BackendFactory", "BackendSpec"]
