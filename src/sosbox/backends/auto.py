"""The default backend: closed form where it is exact, an SDP solver otherwise."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sosbox.backends.base import Backend
from sosbox.backends.clarabel_backend import make_clarabel
from sosbox.backends.separable import make_separable
from sosbox.core.template import FamilyTemplate

__all__ = ["make_auto"]


def make_auto(family: FamilyTemplate, options: Mapping[str, Any]) -> Backend:
    """``separable`` for separable families, otherwise ``clarabel``.

    ``options`` go to the SDP backend; the closed form takes none.
    """
    if family.separable:
        return make_separable(family, {})
    return make_clarabel(family, options)
