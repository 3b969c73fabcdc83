"""Plugins: the test distribution (found through its entry point), errors, ``sosbox plugins``.

The test plugin lives in ``tests/fixtures/sosbox-testplugin``; the test
configuration registers it from its prebuilt dist-info without installing it
(conftest.py, tests/plugins/test_fixture_plugin.py).  It is never imported here:
everything is looked up by name in the registry built from the ``sosbox``
entry-point group.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from core_helpers import assert_children_cover, random_boxes, range_parameters, ranges

import sosbox
from sosbox import ConfigError, PluginError, QuadraticConstraint, hookimpl
from sosbox.backends.base import BackendSpec
from sosbox.backends.separable import make_separable
from sosbox.cli.main import command_registry
from sosbox.core.certificate import verify_batch
from sosbox.core.decisions import Status
from sosbox.core.normal_form import normalise, sample_values
from sosbox.plugins.manager import Registry, build_plugin_manager
from sosbox.splitting.strategies import SplitStrategy

FAMILY, BACKEND, SPLIT = "testplugin-bilinear", "testplugin-counting", "testplugin-thirds"
ORIGIN = "sosbox-testplugin 0.1.0 (entry point 'testplugin')"
SDP_BACKENDS = ["clarabel", "scs", "cvxpy"]


def _bilinear_data(truth: np.ndarray) -> np.ndarray:
    robots = np.array([[3.0, 2.0], [-2.5, 3.1], [2.2, -3.7], [-3.3, -2.4], [0.4, 3.9]])
    a = (truth[0] - robots[:, 0]) * (truth[1] - robots[:, 1])
    return np.column_stack([robots, a])


def test_test_plugin_is_found_through_its_entry_point(registry: Registry) -> None:
    assert registry.families.origins[FAMILY] == ORIGIN
    assert registry.backends.origins[BACKEND] == ORIGIN
    assert registry.splits.origins[SPLIT] == ORIGIN
    # Without entry points the names are unknown: they do come from the entry point.
    bare = Registry(build_plugin_manager(load_entry_points=False))
    for table in (bare.families, bare.backends, bare.splits):
        assert not {FAMILY, BACKEND, SPLIT} & set(table.names())
    with pytest.raises(PluginError, match=FAMILY):
        bare.families.get(FAMILY)
    names = {name for name, _ in registry.plugin_manager.list_name_plugin()}
    assert "testplugin" in names


def test_plugin_family_has_a_cross_term(registry: Registry) -> None:
    template = registry.families.get(FAMILY).build()
    assert template.name == FAMILY and template.dim == 2 and template.n_parameters == 3
    assert not template.separable
    F = template.constraints[0].gram(np.array([[1.0, 2.0, 3.0]]))[0]
    # (x - 1)(y - 2) - 3 = xy - 2x - y + 2 - 3
    assert np.allclose(F, [[0.0, 0.5, -1.0], [0.5, 0.0, -0.5], [-1.0, -0.5, -1.0]])


@pytest.mark.parametrize("backend", [*SDP_BACKENDS, "auto"])
def test_non_separable_family_runs_through_the_sdp_backends(backend: str) -> None:
    truth = np.array([0.7, -1.3])
    result = sosbox.search(
        FAMILY, _bilinear_data(truth), ([-4, -4], [4, 4]), backend=backend, min_size=1e-3
    )
    assert result.family == FAMILY and result.complete
    assert result.contains(truth, 1e-9)
    best = result.best
    assert best is not None and best.box.contains(truth.tolist()) and best.size < 0.05
    # A rejected certificate (an iterative solver's inaccurate answer) is sound, so
    # only a loose bound: how many there are depends on the solver's version.
    stats = result.stats
    assert stats.certificates > 20 and stats.certificates_rejected <= 0.05 * stats.certificates


def test_separable_backend_refuses_a_non_separable_family(registry: Registry) -> None:
    with pytest.raises(ConfigError, match="separable"):
        sosbox.search(FAMILY, _bilinear_data(np.zeros(2)), ([-4, -4], [4, 4]), backend="separable")
    template = registry.families.get(FAMILY).build()
    with pytest.raises(ConfigError, match=FAMILY):
        registry.backends.get("separable").factory(template, {})


@pytest.mark.parametrize("name", SDP_BACKENDS)
def test_sdp_certificates_on_the_cross_term_family_are_sound(name: str, registry: Registry) -> None:
    """Certificates verify, and no certified box has a sign change on a dense grid."""
    template = registry.families.get(FAMILY).build()
    constraint = template.constraints[0]
    rng = np.random.default_rng(17)
    K = 300 if name == "clarabel" else 120
    c = rng.uniform(-5.0, 5.0, (K, 2))
    h = 10.0 ** rng.uniform(-2.0, 0.5, (K, 2))
    lo, hi = c - h, c + h
    theta = np.column_stack([rng.uniform(-5.0, 5.0, (K, 2)), rng.uniform(-20.0, 20.0, K)])
    P_u = normalise(constraint.gram(theta), lo, hi)
    values = sample_values(P_u)
    sign = np.where(np.all(values > 0.0, axis=1), 1.0, -1.0)
    backend = registry.backends.get(name).factory(template, {})
    decisions = backend.decide(P_u * sign[:, None, None])
    certified = np.flatnonzero(decisions.status == Status.INCONSISTENT)
    assert certified.size > 0.3 * K
    ok = verify_batch(
        constraint,
        theta[certified],
        lo[certified],
        hi[certified],
        sign[certified],
        decisions.sigma[certified],
        decisions.eps[certified],
    )
    assert ok.all()
    # Independent check: sign * f > 0 on a 41 x 41 grid of each certified box.
    t = np.linspace(-1.0, 1.0, 41)
    U = np.stack(np.meshgrid(t, t), axis=-1).reshape(-1, 2)
    for k in certified.tolist():
        X = c[k] + h[k] * U
        f = (X[:, 0] - theta[k, 0]) * (X[:, 1] - theta[k, 1]) - theta[k, 2]
        assert np.all(sign[k] * f > 0.0), f"{name} certified a box the hyperbola crosses ({k})"
    # And a grid sign change is never certified.
    for k in range(K):
        X = c[k] + h[k] * U
        f = (X[:, 0] - theta[k, 0]) * (X[:, 1] - theta[k, 1]) - theta[k, 2]
        if f.min() < 0.0 < f.max():
            assert decisions.status[k] != Status.INCONSISTENT


def test_plugin_backend_is_used_by_name(registry: Registry, range2d: QuadraticConstraint) -> None:
    factory: Any = registry.backends.get(BACKEND).factory
    before = len(factory.instances)
    truth = np.array([1.25, -0.6])
    rng = np.random.default_rng(8)
    robots = truth + rng.uniform(-10.0, 10.0, (12, 2))
    theta = range_parameters(robots, ranges(truth, robots))
    box = ([-8, -8], [8, 8])
    counted = sosbox.search(range2d, theta, box, backend=BACKEND, min_size=1e-3)
    assert len(factory.instances) == before + 1
    backend = factory.instances[-1]
    assert backend.calls > 0 and backend.problems == counted.stats.solves > 0
    assert counted.settings["backend"] == BACKEND
    # It delegates to clarabel: the paving is clarabel's, and it holds the truth.
    plain = sosbox.search(range2d, theta, box, backend="clarabel", min_size=1e-3)
    assert np.array_equal(counted.leaves_lo, plain.leaves_lo)
    assert np.array_equal(counted.leaves_hi, plain.leaves_hi)
    assert counted.contains(truth, 1e-9)
    best = counted.best
    assert best is not None and best.box.contains(truth.tolist())


def test_plugin_split_strategy_is_used_by_name(
    registry: Registry, range2d: QuadraticConstraint
) -> None:
    strategy = registry.splits.get(SPLIT)
    rng = np.random.default_rng(2)
    for n in (1, 2, 3):
        lo, hi = random_boxes(rng, 10, n)
        child_lo, child_hi = strategy.split(lo, hi)
        assert child_lo.shape == (10, 3, n)
        assert_children_cover(lo, hi, child_lo, child_hi)
    truth = np.array([4.1, 5.3])
    robots = truth + rng.uniform(-10.0, 10.0, (10, 2))
    theta = range_parameters(robots, ranges(truth, robots))
    result = sosbox.search(
        range2d, theta, ([0, 0], [9, 9]), split=SPLIT, fallback_split=SPLIT, min_size=1e-3
    )
    assert result.settings["split"] == SPLIT and result.contains(truth, 1e-9)
    # Every leaf side is 9 / 3^k: only thirds were cut.
    widths = (result.leaves_hi - result.leaves_lo).ravel()
    powers = np.log(9.0 / widths) / np.log(3.0)
    assert np.allclose(powers, np.round(powers), atol=1e-9)
    best = result.best
    assert best is not None and best.box.contains(truth.tolist())


class _Named:
    """A plugin object with a readable name (pluggy names plugins by ``__name__``)."""

    def __init__(self, name: str, hooks: dict[str, Any]) -> None:
        self.__name__ = name
        for hook, fn in hooks.items():
            setattr(self, hook, hookimpl(fn))


def _backend_plugin(plugin: str, backend: str) -> _Named:
    def sosbox_backends() -> list[BackendSpec]:
        return [BackendSpec(backend, make_separable, f"from {plugin}")]

    return _Named(plugin, {"sosbox_backends": sosbox_backends})


def test_two_plugins_registering_one_name_are_both_named() -> None:
    one, two = _backend_plugin("alpha_plugin", "dup"), _backend_plugin("beta_plugin", "dup")
    pm = build_plugin_manager(load_entry_points=False, extra=[one, two])
    with pytest.raises(PluginError) as info:
        Registry(pm)
    message = str(info.value)
    assert "'dup'" in message and "alpha_plugin" in message and "beta_plugin" in message


def test_a_plugin_cannot_take_a_built_in_name() -> None:
    pm = build_plugin_manager(load_entry_points=False, extra=[_backend_plugin("gamma", "clarabel")])
    with pytest.raises(PluginError) as info:
        Registry(pm)
    assert "sosbox (built-in)" in str(info.value) and "gamma" in str(info.value)


def test_plain_hook_objects_register_too() -> None:
    class Hooks:
        @hookimpl
        def sosbox_split_strategies(self) -> list[SplitStrategy]:
            return [SplitStrategy("halves-x", lambda lo, hi: (lo[:, None], hi[:, None]))]

    registry = Registry(build_plugin_manager(load_entry_points=False, extra=[Hooks()]))
    assert registry.splits.get("halves-x").name == "halves-x"
    assert registry.splits.origins["halves-x"].startswith("plugin ")


def test_broken_plugins_give_plugin_errors() -> None:
    def raises() -> list[BackendSpec]:
        raise RuntimeError("boom")

    pm = build_plugin_manager(
        load_entry_points=False, extra=[_Named("broken", {"sosbox_backends": raises})]
    )
    with pytest.raises(PluginError, match=r"broken.*boom"):
        Registry(pm)

    def nameless() -> list[object]:
        return [object()]

    pm = build_plugin_manager(
        load_entry_points=False, extra=[_Named("nameless", {"sosbox_backends": nameless})]
    )
    with pytest.raises(PluginError, match="without a name"):
        Registry(pm)


def test_unknown_names_list_the_available_ones(
    registry: Registry, range2d: QuadraticConstraint
) -> None:
    for table in (registry.families, registry.backends, registry.splits):
        with pytest.raises(PluginError) as info:
            table.get("no-such-thing")
        message = str(info.value)
        assert "'no-such-thing'" in message
        for name in table.names():
            assert name in message
    theta = np.array([[0.0, 0.0, 1.0]])
    with pytest.raises(PluginError, match=r"unknown backend 'nope'.*clarabel"):
        sosbox.search(range2d, theta, ([-2, -2], [2, 2]), backend="nope")
    with pytest.raises(PluginError, match=rf"unknown split strategy 'nope'.*{SPLIT}"):
        sosbox.search(range2d, theta, ([-2, -2], [2, 2]), split="nope")
    with pytest.raises(PluginError, match=rf"unknown constraint family 'nope'.*{FAMILY}"):
        sosbox.search("nope", theta, ([-2, -2], [2, 2]))


def _sosbox_command() -> list[str]:
    script = Path(sys.executable).with_name("sosbox")
    return [str(script)] if script.exists() else [sys.executable, "-m", "sosbox.cli.main"]


def test_sosbox_plugins_lists_everything_with_its_origin(registry: Registry) -> None:
    proc = subprocess.run(
        [*_sosbox_command(), "plugins"], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    lines = proc.stdout.splitlines()
    rows = command_registry().describe()  # the registry plus the command line's own commands
    assert len(lines) == len(rows) == len(registry.describe()) + 1
    for (kind, name, origin, _text), line in zip(rows, lines, strict=True):
        assert line.split()[: len(kind.split())] == kind.split()
        assert f" {name} " in line and origin in line
    ours = [line for line in lines if ORIGIN in line]
    assert len(ours) == 3
    assert any(FAMILY in line and line.startswith("constraint family") for line in ours)
    assert any(BACKEND in line and line.startswith("backend") for line in ours)
    assert any(SPLIT in line and line.startswith("split strategy") for line in ours)
    for builtin in ("separable", "clarabel", "scs", "cvxpy", "quad", "offset", "bisect-longest"):
        assert any(f" {builtin} " in line and "sosbox (built-in)" in line for line in lines)
    assert any(line.startswith("command") and " search " in line for line in lines)
