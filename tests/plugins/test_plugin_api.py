"""``sosbox.plugin_api``: the one module a plugin imports, light and complete."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

import sosbox
import sosbox.plugin_api as api

#: Names a plugin author relies on (the brief of the plugin API).
EXPECTED = {
    "hookimpl", "CliCommand", "ConstraintFamilySpec", "BackendSpec", "SplitStrategy",
    "QuadraticConstraint", "ConstraintFamily", "FamilyTemplate", "GramTemplate",
    "Settings", "load_toml", "SearchResult", "Cluster", "LEAF_KINDS", "LeafKind", "StopReason",
    "search", "get_registry", "BackendBase",
    "SosboxError", "ConfigError", "DataError", "PluginError", "BackendError",
    "read_records", "check_writable", "check_distinct", "Writer", "write_together",
    "write_atomically", "prepare", "commit", "discard", "json_bytes",
    "add_search_flags", "settings_overrides", "to_jsonable", "dumps",
    "exact_origin", "shift_parameters", "shift_outward", "recentre", "points_in_boxes", "Box",
}  # fmt: skip

HEAVY = ("sympy", "scipy", "matplotlib", "cvxpy", "clarabel", "scs", "tqdm")


def test_every_expected_name_is_exported() -> None:
    assert set(api.__all__) >= EXPECTED
    assert sorted(api.__all__) == sorted(set(api.__all__))  # no duplicates


@pytest.mark.parametrize("name", sorted(api.__all__))
def test_every_name_resolves_to_the_object_where_it_lives(name: str) -> None:
    value = getattr(api, name)
    assert value is not None
    home = getattr(value, "__module__", None)
    if isinstance(home, str) and home.startswith("sosbox.") and hasattr(value, "__qualname__"):
        assert getattr(importlib.import_module(home), value.__qualname__) is value


def test_plugins_name_leaf_kinds_and_stop_reasons_by_enum() -> None:
    """``LeafKind`` codes index ``LEAF_KINDS``; ``StopReason`` members are their strings."""
    assert [api.LEAF_KINDS[kind] for kind in api.LeafKind] == [k.label for k in api.LeafKind]
    assert api.LEAF_KINDS.index("resolved") == api.LeafKind.RESOLVED
    assert api.LeafKind.DEAD_END.label == "dead_end"
    assert api.StopReason.EXHAUSTED == "exhausted" and f"{api.StopReason.MAX_BOXES}" == "max_boxes"
    assert api.dumps({"stop": api.StopReason.TIME_BUDGET}) == '{\n  "stop": "time_budget"\n}'


def test_same_objects_as_the_top_level_package() -> None:
    for name in ("search", "Settings", "SearchResult", "hookimpl", "CliCommand", "Box"):
        assert getattr(api, name) is getattr(sosbox, name)


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        api.nope  # noqa: B018
    assert not hasattr(api, "_LAZY_NOT_THERE")


def test_dir_lists_the_public_names() -> None:
    assert set(api.__all__) <= set(dir(api))


@pytest.mark.parametrize("module", ["sosbox", "sosbox.plugin_api"])
def test_import_is_light(module: str) -> None:
    code = f"import sys, {module}; print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_cli_helpers_stay_light() -> None:
    """A plugin's ``configure`` adds the search flags at every start: no heavy import."""
    code = (
        "import sys, argparse; from sosbox.plugin_api import add_search_flags, SEARCH_FLAGS; "
        "add_search_flags(argparse.ArgumentParser()); "
        "from sosbox.plugin_api import read_records, json_bytes, points_in_boxes, recentre; "
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
