"""Loading entry-point plugins one by one: broken ones are skipped with a warning naming them.

Fake distributions (``NAME-VERSION.dist-info`` with ``METADATA`` and
``entry_points.txt``, plus a module) are written to a temporary directory put
on ``sys.path`` (or ``PYTHONPATH`` for a subprocess): nothing is installed.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import warnings
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import sosbox
from sosbox import PluginError
from sosbox.cli.main import main
from sosbox.plugins import manager
from sosbox.plugins.manager import PluginWarning, get_registry

GOOD_SPLIT = "fake-halves"
_GOOD = """
from sosbox import hookimpl
from sosbox.splitting.strategies import SplitStrategy

def _halves(lo, hi):
    import numpy as np
    mid = (lo + hi) / 2
    return np.stack([lo, np.where(np.arange(lo.shape[1]) == 0, mid, lo)], 1), np.stack(
        [np.where(np.arange(lo.shape[1]) == 0, mid, hi), hi], 1)

@hookimpl
def sosbox_split_strategies():
    return [SplitStrategy("fake-halves", _halves, "halves of x (fake plugin)")]
"""
_BACKEND = """
from sosbox import hookimpl
from sosbox.backends.base import BackendSpec
from sosbox.backends.separable import make_separable

@hookimpl
def sosbox_backends():
    return [BackendSpec({name!r}, make_separable, "fake")]
"""
#: distribution, version, entry point, module, source
BROKEN = {
    "importfail": ("0.2", "imp", "sosbox_fake_importfail", "import sosbox_fake_nowhere\n"),
    "hookfail": (
        "0.3",
        "hook",
        "sosbox_fake_hookfail",
        "from sosbox import hookimpl\n\n@hookimpl\ndef sosbox_backends():\n"
        "    raise RuntimeError('solver table missing')\n",
    ),
    "garbage": (
        "1.1",
        "junk",
        "sosbox_fake_garbage",
        "from sosbox import hookimpl\n\n@hookimpl\ndef sosbox_constraint_families():\n"
        "    return 42\n",
    ),
}


def _fake_dist(site: Path, dist: str, version: str, entry: str, module: str, source: str) -> None:
    info = site / f"{dist.replace('-', '_')}-{version}.dist-info"  # as wheels name it
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(f"[sosbox]\n{entry} = {module}\n")
    (site / f"{module}.py").write_text(textwrap.dedent(source))


def _fake_site(root: Path, broken: bool = True, twins: bool = False) -> Path:
    site = root / "site"
    _fake_dist(site, "fake-good", "1.0", "good", "sosbox_fake_good", _GOOD)
    if broken:
        for dist, (version, entry, module, source) in BROKEN.items():
            _fake_dist(site, dist, version, entry, module, source)
    if twins:
        for dist in ("twin-a", "twin-b"):
            src = _BACKEND.format(name="twin")
            _fake_dist(site, dist, "1.0", dist.replace("-", "_"), f"sosbox_fake_{dist[-1]}", src)
        src = _BACKEND.format(name="clarabel")
        _fake_dist(site, "thief", "0.1", "thief", "sosbox_fake_thief", src)
    return site


@pytest.fixture
def on_path(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Iterator[Path]:
    """A site directory of fake distributions on ``sys.path``, registries rebuilt around it."""
    for name in (manager.AUTOLOAD_ENV, manager.DISABLE_ENV):
        monkeypatch.delenv(name, raising=False)
    site = _fake_site(tmp_path, twins=True)
    monkeypatch.syspath_prepend(str(site))
    # A cache of its own: the session's registry (and its plugins' state) survives the test.
    monkeypatch.setattr(manager, "_cached_registry", cache(manager._cached_registry.__wrapped__))
    yield site
    for name in [m for m in sys.modules if m.startswith("sosbox_fake_")]:
        del sys.modules[name]


def _warnings(**kwargs: object) -> tuple[manager.Registry, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        registry = get_registry(**kwargs)  # type: ignore[arg-type]
    return registry, [str(w.message) for w in caught if issubclass(w.category, PluginWarning)]


def test_broken_plugins_are_skipped_with_a_warning_naming_them(on_path: Path) -> None:
    registry, messages = _warnings()
    expected = {
        "importfail 0.2 (entry point 'imp')": "sosbox_fake_nowhere",
        "hookfail 0.3 (entry point 'hook')": "solver table missing",
        "garbage 1.1 (entry point 'junk')": "returned int, not a list",
        "thief 0.1 (entry point 'thief')": "backend 'clarabel' is taken by sosbox (built-in)",
    }
    for label, reason in expected.items():
        assert [m for m in messages if label in m and reason in m], (label, messages)
    # The rest works: the good fake plugin, the installed ones and the built-ins.
    assert registry.splits.origins[GOOD_SPLIT] == "fake-good 1.0 (entry point 'good')"
    assert registry.families.origins["testplugin-bilinear"].startswith("sosbox-testplugin")
    assert registry.backends.origins["clarabel"] == "sosbox (built-in)"
    names = {name for name, _ in registry.plugin_manager.list_name_plugin()}
    assert "good" in names and not {"imp", "hook", "junk"} & names


def test_two_plugins_with_one_name_make_it_unusable_but_nothing_else(on_path: Path) -> None:
    registry, messages = _warnings()
    a, b = "twin-a 1.0 (entry point 'twin_a')", "twin-b 1.0 (entry point 'twin_b')"
    assert any("backend 'twin'" in m and a in m and b in m for m in messages)
    with pytest.raises(PluginError, match=r"'twin' is registered by twin-a.*twin-b.*disable"):
        registry.backends.get("twin")
    rows = [row for row in registry.describe() if row[1] == "twin"]
    assert len(rows) == 1 and a in rows[0][2] and b in rows[0][2]
    # Disabling one (by distribution name) resolves it.
    registry, _ = _warnings(disable=["twin-b"])
    assert registry.backends.origins["twin"] == a


def test_python_search_works_despite_broken_plugins(on_path: Path) -> None:
    truth = np.array([1.0, 2.0])
    robots = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0], [4.0, 4.0]])
    theta = np.column_stack([robots, np.linalg.norm(robots - truth, axis=1)])
    with pytest.warns(PluginWarning) as caught:
        result = sosbox.search("range2d", theta, ([-8, -8], [8, 8]), split=GOOD_SPLIT)
    assert any("importfail 0.2 (entry point 'imp')" in str(w.message) for w in caught)
    assert result.complete and result.contains(truth, 1e-9)


def test_disabling_by_argument_or_environment(
    on_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    registry, messages = _warnings(disable=["imp", "hookfail", "Garbage", "thief", "twin_b"])
    assert messages == []
    assert GOOD_SPLIT in registry.splits.names()
    monkeypatch.setenv(manager.DISABLE_ENV, "imp, hook garbage,thief,twin-a")
    registry, messages = _warnings()
    assert messages == []
    assert registry.backends.origins["twin"].startswith("twin-b")
    monkeypatch.setenv(manager.AUTOLOAD_ENV, "1")
    registry, messages = _warnings()
    assert messages == []
    assert {row[2] for row in registry.describe()} == {"sosbox (built-in)"}
    assert "sosbox_fake_importfail" not in sys.modules


def test_cli_reports_each_broken_plugin_in_one_line(
    on_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plugins"]) == 0
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert all(line.startswith("sosbox: warning: ") for line in lines)
    for label in ("importfail 0.2 (entry point 'imp')", "hookfail 0.3 (entry point 'hook')"):
        assert sum(label in line for line in lines) == 1
    assert "Traceback" not in err
    assert any(GOOD_SPLIT in line and "fake-good 1.0" in line for line in out.splitlines())
    # A command building two registries (its own and the core's) still warns once per plugin.
    manager.clear_registry_cache()
    assert main(["search", "range2d", str(on_path / "none.csv"), "--box", "0", "0", "1", "1"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert sum("importfail 0.2 (entry point 'imp')" in line for line in lines) == 1
    assert lines[-1].startswith("sosbox: error: ") and "none.csv" in lines[-1]
    manager.clear_registry_cache()
    assert main(["--disable-plugin", "imp", "--disable-plugin=hookfail", "plugins"]) == 0
    _, err = capsys.readouterr()
    assert "importfail" not in err and "hookfail" not in err and "garbage" in err
    assert manager.DISABLE_ENV not in os.environ  # restored after the command


def test_version_builds_no_registry(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("--version loaded plugins")

    monkeypatch.setattr(manager, "build_plugin_manager", refuse)
    assert main(["--version"]) == 0
    assert main(["--disable-plugin", "x", "--version"]) == 0
    out, err = capsys.readouterr()
    assert out == f"sosbox {sosbox.__version__}\n" * 2 and err == ""


def _sosbox(site: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SOSBOX_")}
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    script = Path(sys.executable).with_name("sosbox")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "sosbox.cli.main"]
    return subprocess.run(
        [*command, *args], capture_output=True, text=True, env=env, timeout=120, check=False
    )


def test_real_command_line_with_a_broken_plugin_on_pythonpath(tmp_path: Path) -> None:
    site = _fake_site(tmp_path)
    marker = tmp_path / "imported"
    (site / "sosbox_fake_importfail.py").write_text(
        f"open({str(marker)!r}, 'w').close()\nimport sosbox_fake_nowhere\n"
    )
    version = _sosbox(site, "--version")
    assert (version.returncode, version.stdout, version.stderr) == (
        0,
        f"sosbox {sosbox.__version__}\n",
        "",
    )
    assert not marker.exists()  # --version imported no plugin
    listing = _sosbox(site, "plugins")
    assert listing.returncode == 0
    assert "Traceback" not in listing.stderr
    lines = listing.stderr.splitlines()
    assert len(lines) == len(BROKEN)
    for dist, (version_, entry, _, _) in BROKEN.items():
        label = f"{dist} {version_} (entry point {entry!r})"
        assert sum(line.startswith("sosbox: warning: skipped plugin " + label) for line in lines)
    assert GOOD_SPLIT in listing.stdout and "search" in listing.stdout
    quiet = _sosbox(site, "--disable-plugin", "imp", "--disable-plugin", "hook", "plugins")
    assert quiet.returncode == 0 and quiet.stderr.count("sosbox: warning:") == 1
