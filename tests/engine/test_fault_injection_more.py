"""Faulty backends, continued: broken factories, invalid settings, the command line.

The faulty backends and the search helper are those of :mod:`test_fault_injection`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from suite_support import range_family
from test_fault_injection import BOX, Raising, _range_theta, _search

import sosbox
from sosbox import BackendError, ConfigError, Settings, hookimpl
from sosbox.backends.base import BackendSpec
from sosbox.cli import commands
from sosbox.cli.main import main
from sosbox.core.settings import load_toml
from sosbox.core.template import FamilyTemplate
from sosbox.plugins import manager
from sosbox.plugins.manager import Registry, build_plugin_manager
from sosbox.plugins.records import ConstraintFamilySpec

# --------------------------------------------------------------------------
# Construction: factories, objects without decide.


def _plugin(**factories: Callable[..., Any]) -> object:
    class Plugin:
        @hookimpl
        def sosbox_backends(self) -> list[BackendSpec]:
            return [BackendSpec(name, f) for name, f in factories.items()]

        @hookimpl
        def sosbox_constraint_families(self) -> list[ConstraintFamilySpec]:
            return [ConstraintFamilySpec("fi-range2d", lambda: range_family(2).template)]

    return Plugin()


def _registry(**factories: Callable[..., Any]) -> Registry:
    return Registry(build_plugin_manager(load_entry_points=False, extra=[_plugin(**factories)]))


def _type_error_factory(family: FamilyTemplate, options: Any) -> Any:
    return len(3)  # type: ignore[arg-type]


def _no_decide_factory(family: FamilyTemplate, options: Any) -> Any:
    return object()


def _config_error_factory(family: FamilyTemplate, options: Any) -> Any:
    raise ConfigError("backend 'picky': unknown option 'x'")


@pytest.mark.parametrize(
    ("factory", "fragment"),
    [
        (_type_error_factory, "backend 'broken': its factory raised TypeError: "),
        (_no_decide_factory, "backend 'broken': its factory returned 'object', which has no"),
    ],
)
def test_a_broken_factory_is_a_backend_error(factory: Callable[..., Any], fragment: str) -> None:
    with pytest.raises(BackendError) as info:
        sosbox.search(
            range_family(2),
            _range_theta(),
            BOX,
            backend="broken",
            registry=_registry(broken=factory),
        )
    assert str(info.value).startswith(fragment) and "\n" not in str(info.value)


def test_a_factory_config_error_is_kept() -> None:
    with pytest.raises(ConfigError, match=r"^backend 'picky': unknown option 'x'$"):
        sosbox.search(
            range_family(2),
            _range_theta(),
            BOX,
            backend="picky",
            registry=_registry(picky=_config_error_factory),
        )


def test_an_object_without_decide_is_refused_by_the_engine() -> None:
    with pytest.raises(BackendError, match=r"^backend 'object' has no decide"):
        _search(range_family(2), _range_theta(), object())


# --------------------------------------------------------------------------
# Settings.


@pytest.mark.parametrize("value", ["ignore", "", None, 1, "STOP"])
def test_on_backend_error_is_validated(value: Any) -> None:
    with pytest.raises(ConfigError, match="on_backend_error must be one of stop, undecided"):
        Settings(on_backend_error=value)


def test_a_binary_config_file_is_one_config_error(tmp_path: Path) -> None:
    path = tmp_path / "settings.toml"
    path.write_bytes(b'backend = "auto"\n\xff\xfe\x00\x89PNG\r\n')
    with pytest.raises(ConfigError) as info:
        load_toml(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "UTF-8" in message and "\n" not in message
    assert info.value.__cause__ is None and info.value.__suppress_context__


# --------------------------------------------------------------------------
# The command line.


@pytest.fixture
def cli_registry(monkeypatch: pytest.MonkeyPatch) -> Callable[..., None]:
    def install(**factories: Callable[..., Any]) -> None:
        pm = build_plugin_manager(load_entry_points=False, extra=[commands, _plugin(**factories)])
        registry = Registry(pm)
        monkeypatch.setattr(manager, "get_registry", lambda extra=(): registry)

    return install


def _csv(tmp_path: Path) -> Path:
    theta = _range_theta()
    path = tmp_path / "ranges.csv"
    rows = [",".join(repr(float(v)) for v in row) for row in theta]
    path.write_text("p0,p1,r\n" + "\n".join(rows) + "\n")
    return path


def _search_cli(tmp_path: Path, backend: str, *extra: str) -> int:
    """``sosbox search fi-range2d`` on :func:`_csv`'s parameters with ``backend``."""
    box = ["--box", "-4", "-4", "4", "4"]
    return main(["search", "fi-range2d", str(_csv(tmp_path)), *box, "--backend", backend, *extra])


def _exploding(family: FamilyTemplate, options: Any) -> Raising:
    backend = Raising(RuntimeError("solver exploded"))
    backend.name = "exploding"
    return backend


def test_cli_a_raising_backend_is_one_line_and_exit_2(
    cli_registry: Callable[..., None], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cli_registry(exploding=_exploding)
    status = _search_cli(tmp_path, "exploding")
    err = capsys.readouterr().err
    assert status == 2
    assert err == "sosbox: error: backend 'exploding' failed: RuntimeError: solver exploded\n"


def test_cli_undecided_from_the_config_file_completes(
    cli_registry: Callable[..., None], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cli_registry(exploding=_exploding)
    config = tmp_path / "sosbox.toml"
    config.write_text('on_backend_error = "undecided"\nmin_size = 0.5\n')
    status = _search_cli(tmp_path, "exploding", "--config", str(config))
    out = capsys.readouterr()
    assert status == 0, out.err
    assert "stop: exhausted" in out.out


def test_cli_a_broken_factory_is_one_line_and_exit_2(
    cli_registry: Callable[..., None], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cli_registry(broken=_type_error_factory)
    status = _search_cli(tmp_path, "broken")
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("sosbox: error: backend 'broken': its factory raised TypeError")
    assert err.count("\n") == 1 and "Traceback" not in err
