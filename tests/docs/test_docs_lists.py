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


# --------------------------------------------------------------------------- sosbox map's tables
# The range plugin's tables (formats, methods, models, executors) are what --format,
# --method, --model and --executor offer; the docs list the same names, in the same order.


@pytest.fixture
def range_plugin() -> None:
    pytest.importorskip("sosbox_range")


def _braced(text: str, flag: str) -> list[str]:
    """The choices of ``flag {a,b,c}`` in ``text`` (its first mention)."""
    match = re.search(re.escape(flag) + r" \{([a-z,-]+)\}", text)
    assert match is not None, f"no {flag} {{...}} in the text"
    return match.group(1).split(",")


def _row(path: Path, flag: str) -> str:
    """The table row of ``path`` that documents ``flag``."""
    rows = [
        ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.startswith(f"| `{flag}")
    ]
    assert rows, f"{path.name}: no row for {flag}"
    return rows[0]


def _quoted(text: str) -> list[str]:
    return re.findall(r'"([a-z][a-z-]*)"', text)


def test_the_format_lists_name_every_output_format(range_plugin: None) -> None:
    from sosbox_range.output.formats import FORMATS, SUFFIXES

    expected = list(FORMATS)
    for page in ("reference.md", "range-mapping.md"):
        assert _braced(_row(DOCS / page, "--format"), "--format") == expected, page
    reference = _between(DOCS / "reference.md", "the one the suffix of `-o` names", "else")
    guide = _between(DOCS / "range-mapping.md", "the suffix of `-o`:", "any other name")
    for text in (reference, guide):
        assert re.findall(r"`(\.[a-z]+)`", text) == list(SUFFIXES)
    sections = _between(DOCS / "range-mapping.md", "## Output formats", "\n## ")
    for name in FORMATS:
        assert f"`{name}`" in sections, f"range-mapping.md: {name} not described"


def test_the_method_lists_name_every_estimator(range_plugin: None) -> None:
    from sosbox_range.estimators.registry import ESTIMATORS

    expected = ["sosbox", *ESTIMATORS]
    for page in ("reference.md", "range-mapping.md"):
        assert re.findall(r"`([a-z][a-z-]*)`", _row(DOCS / page, "--method")) == expected, page
    table = _between(DOCS / "range-mapping.md", "| method | estimate | box |", "\n\n")
    assert re.findall(r"^\| `([a-z-]+)`", table, re.MULTILINE) == expected


def test_the_model_lists_name_every_model(range_plugin: None) -> None:
    from sosbox_range.models.registry import MODELS

    expected = list(MODELS)
    assert _braced(_row(DOCS / "reference.md", "--model"), "--model") == expected
    assert _braced(_row(DOCS / "range-mapping.md", "--model"), "--model") == expected
    toml = _between(DOCS / "reference.md", "The `[map]` keys of the model", "```\n\n")
    (line,) = (ln for ln in toml.splitlines() if ln.startswith("model ="))
    assert sorted(_quoted(line)) == sorted(expected)


def test_the_executor_lists_name_every_executor(range_plugin: None) -> None:
    from sosbox_range.parallel.executors import EXECUTORS

    expected = list(EXECUTORS)
    row = _row(DOCS / "reference.md", "--executor")
    assert _braced(row, "--executor") == expected
    described = row.split(" | ", 1)[1]
    assert re.findall(r"`([a-z]+)`(?: \(default\))?:", described) == expected
    toml = _between(DOCS / "reference.md", "The `[map]` keys of the execution", "```\n\n")
    (line,) = (ln for ln in toml.splitlines() if ln.startswith("executor ="))
    assert _quoted(line.split("#", 1)[1]) == expected
