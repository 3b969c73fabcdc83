"""Start-up: what registering plugins imports, and entry points discovered once per process."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
from functools import cache

import pytest

from sosbox.cli import commands
from sosbox.plugins import manager

#: Imported only when used: none of them to list or register plugins.
HEAVY = ("sympy", "scipy", "matplotlib", "clarabel", "scs", "cvxpy", "tqdm")


def _loaded_after(code: str) -> list[str]:
    check = f"\nprint(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", "import sys\n" + code + check],
        capture_output=True,
        text=True,
        check=True,
    )
    return list(eval(out.stdout.strip().splitlines()[-1]))


def test_registering_the_built_ins_imports_no_solver() -> None:
    code = (
        "from sosbox.plugins.manager import Registry, build_plugin_manager\n"
        "registry = Registry(build_plugin_manager(load_entry_points=False))\n"
        "assert {'clarabel', 'scs', 'cvxpy', 'auto'} <= set(registry.backends.names())\n"
    )
    assert _loaded_after(code) == []


def test_sosbox_plugins_imports_nothing_heavy() -> None:
    code = (
        "import contextlib, io\n"
        "from sosbox.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as listing:\n"
        "    assert main(['plugins', '-v']) == 0\n"
        "assert 'range2d-bounded' in listing.getvalue()\n"
    )
    assert _loaded_after(code) == []


def test_entry_points_are_discovered_once_per_process(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(manager.AUTOLOAD_ENV, raising=False)
    monkeypatch.delenv(manager.DISABLE_ENV, raising=False)
    monkeypatch.setattr(manager, "_cached_registry", cache(manager._cached_registry.__wrapped__))
    scans = []
    real = importlib.metadata.entry_points

    def counting(**kwargs: object) -> object:
        scans.append(kwargs)
        return real(**kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(importlib.metadata, "entry_points", counting)
    with_commands = manager.get_registry((commands,))  # what the command line builds first
    core = manager.get_registry()  # what a search builds
    assert len(scans) == 1
    assert "search" in with_commands.commands.names() and "search" not in core.commands.names()
    for name in ("range2d", "testplugin-bilinear"):
        ours, theirs = with_commands.families.get(name), core.families.get(name)
        assert (ours.name, ours.description) == (theirs.name, theirs.description)
        assert with_commands.families.origins[name] == core.families.origins[name]
    assert with_commands.plugin_manager.get_plugin("range") is core.plugin_manager.get_plugin(
        "range"
    )
    manager.get_registry((commands,), disable=["paper"])  # another configuration: a new scan
    assert len(scans) == 2
