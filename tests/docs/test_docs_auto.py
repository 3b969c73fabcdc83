"""Every description of the ``auto`` backend says what :mod:`sosbox.backends.auto` does.

``auto`` picks ``separable`` (the closed form) for separable families and
``batched`` otherwise, with the fallback its options default to; it may fall
back to any solver backend of the registry.  Each passage below must name
those backends, and the passages that list the fallbacks must list exactly the
built-in registry's solver backends.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from sosbox.backends.auto import DEFAULT_FALLBACK
from sosbox.backends.base import registry_resolver
from sosbox.core.settings import Settings
from sosbox.plugins.manager import Registry, build_plugin_manager

ROOT = Path(__file__).resolve().parents[2]
BUILT_IN = Registry(build_plugin_manager(load_entry_points=False))
#: The fallbacks ``auto`` may name in a registry of the built-ins alone.
SOLVERS = registry_resolver(BUILT_IN.backends).solvers()


def _row(document: str, start: str) -> str:
    """The table row (or sentence) of ``document`` that starts with ``start``."""
    text = (ROOT / document).read_text(encoding="utf-8")
    begin = text.index(start)
    return text[begin : text.index("\n", begin + len(start))]


def _paragraph(document: str, containing: str) -> str:
    text = (ROOT / document).read_text(encoding="utf-8")
    at = text.index(containing)
    return text[text.rindex("\n\n", 0, at) : text.index("\n\n", at)]


@pytest.fixture(scope="module")
def backends() -> set[str]:
    return set(BUILT_IN.backends.origins)


def _named(text: str, backends: set[str]) -> set[str]:
    return {name for name in backends if re.search(rf"\b{re.escape(name)}\b", text, re.I)}


LISTING = {
    "architecture": ("docs/architecture.md", "| `auto` |"),
    "reference": ("docs/reference.md", "| `auto` |"),
}
DESCRIBING = {
    "tutorial": _row("docs/tutorial.md", "| `auto` (default) |"),
    "backend how-to": _paragraph("docs/howto-backend-plugin.md", "`auto` (the default"),
    "constraint how-to": _paragraph("docs/howto-constraint-plugin.md", "the `auto` backend"),
    "Settings docstring": Settings.__doc__ or "",
}


def test_auto_is_the_default_and_falls_back_to_clarabel() -> None:
    assert Settings().backend == "auto"
    assert DEFAULT_FALLBACK == "clarabel" and DEFAULT_FALLBACK in SOLVERS
    assert SOLVERS == ["clarabel", "cvxpy", "scs"]


@pytest.mark.parametrize("name", sorted(LISTING))
def test_the_passages_listing_the_fallbacks_list_the_solvers(name: str, backends: set[str]) -> None:
    text = _row(*LISTING[name])
    assert _named(text, backends) == {"auto", "separable", "batched", *SOLVERS}
    default = DEFAULT_FALLBACK
    assert re.search(rf"`{default}` by default|defaulting to `\"{default}\"`", text), text


@pytest.mark.parametrize("name", sorted(DESCRIBING))
def test_every_description_names_separable_batched_and_the_fallback(
    name: str, backends: set[str]
) -> None:
    assert {"separable", "batched", DEFAULT_FALLBACK} <= _named(DESCRIBING[name], backends)


def test_the_registry_description_says_the_same(backends: set[str]) -> None:
    spec = BUILT_IN.backends.get("auto")
    assert {"separable", "batched", DEFAULT_FALLBACK} <= _named(spec.description, backends)
