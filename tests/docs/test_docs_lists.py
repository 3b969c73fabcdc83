"""The lists of built-in backends and split strategies in the docs are the registry's."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from sosbox.plugins.manager import Registry, build_plugin_manager

DOCS = Path(__file__).resolve().parents[2] / "docs"


@pytest.fixture(scope="module")
def builtins() -> Registry:
    return Registry(build_plugin_manager(load_entry_points=False))


def _names(text: str) -> set[str]:
    return set(re.findall(r"`([a-z][a-z-]*)`", text))


def _between(path: Path, start: str, stop: str) -> str:
    text = path.read_text(encoding="utf-8")
    begin = text.index(start)
    return text[begin : text.index(stop, begin)]


def test_the_backend_lists_name_every_built_in_backend(builtins: Registry) -> None:
    expected = set(builtins.backends.origins)
    howto = _between(DOCS / "howto-backend-plugin.md", "sosbox ships", "a plugin can add")
    reference = _between(DOCS / "reference.md", "Built-in: `auto`", "(see [backend options]")
    tutorial = _between(DOCS / "tutorial.md", 'for name in ("auto"', "):")
    assert _names(howto) == expected
    assert _names(reference) == expected
    assert set(re.findall(r'"([a-z]+)"', tutorial)) == expected


def test_the_split_lists_name_every_built_in_strategy(builtins: Registry) -> None:
    expected = set(builtins.splits.origins)
    reference = _between(DOCS / "reference.md", "a registered split strategy:", "or a plugin's")
    assert _names(reference) == expected
