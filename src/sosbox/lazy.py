"""Lazy re-exports (PEP 562): a package's public names imported on first access."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    module: str,
    homes: Mapping[str, str],
    public: Sequence[str],
    cache: MutableMapping[str, Any] | None = None,
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` of ``module``, whose names live in other modules.

    ``homes`` maps each lazy name to the module it is imported from on first
    access; ``dir()`` lists ``public``.  With a ``cache`` (the module's
    ``globals()``), a loaded name is stored there and the hook is not asked again.
    """

    def getattr_(name: str) -> Any:
        home = homes.get(name)
        if home is None:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(home), name)
        if cache is not None:
            cache[name] = value
        return value

    def dir_() -> list[str]:
        return list(public)

    return getattr_, dir_
