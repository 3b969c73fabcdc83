"""Backend specs: declared options, requirements, fallbacks resolved in the search's registry."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest
import sympy
from core_helpers import range_parameters, ranges
from numpy.typing import NDArray
from suite_support import range_family

import sosbox
from sosbox import BackendError, ConfigError, QuadraticConstraint, hookimpl
from sosbox.backends.base import (
    BackendBase,
    BackendResolver,
    BackendSpec,
    decides_by_closed_form,
    own_solver_errors,
    run_description,
)
from sosbox.backends.clarabel_backend import make_clarabel
from sosbox.backends.options import OptionSpec, validate_options
from sosbox.backends.separable import SeparableBackend
from sosbox.core.decisions import Decisions
from sosbox.core.template import FamilyTemplate
from sosbox.plugins.manager import Registry, build_plugin_manager, get_registry

FloatArray = NDArray[np.float64]

TRUTH = np.array([0.7, -0.4])
ROBOTS = TRUTH + np.array([[3.1, 0.4], [-2.2, 2.9], [-0.6, -3.5], [4.0, 4.4], [-4.1, -1.2]])
BOX = ([-4.0, -4.0], [4.0, 4.0])
FAST = {"min_size": 0.05}


def _bilinear() -> QuadraticConstraint:
    x, y, px, py, a = sympy.symbols("x y px py a")
    return QuadraticConstraint("spec-bilinear", (x, y), (px, py, a), (x - px) * (y - py) - a)


def _bilinear_theta() -> FloatArray:
    a = (TRUTH[0] - ROBOTS[:, 0]) * (TRUTH[1] - ROBOTS[:, 1])
    return np.column_stack([ROBOTS, a])


class Counting:
    """Clarabel, counting the problems it is sent."""

    name = "private-counting"

    def __init__(self, family: FamilyTemplate, options: Mapping[str, Any]) -> None:
        self.inner = make_clarabel(family, options)
        self.problems = 0

    def decide(self, problems: FloatArray) -> Decisions:
        self.problems += problems.shape[0]
        return self.inner.decide(problems)


class Raising:
    name = "private-raising"

    def decide(self, problems: FloatArray) -> Decisions:
        raise RuntimeError("solver exploded")


class _Plugin:
    def __init__(self, *specs: BackendSpec) -> None:
        self.specs = list(specs)
        self.built: list[Any] = []

    @hookimpl
    def sosbox_backends(self) -> list[BackendSpec]:
        return self.specs


def _private(*specs: BackendSpec) -> Registry:
    return Registry(build_plugin_manager(load_entry_points=False, extra=[_Plugin(*specs)]))


# --------------------------------------------------------------------------
# Fallbacks are looked up in the running search's registry.


def test_batched_finds_a_fallback_registered_only_in_the_search_registry() -> None:
    built: list[Counting] = []

    def factory(family: FamilyTemplate, options: Mapping[str, Any]) -> Counting:
        built.append(Counting(family, options))
        return built[-1]

    registry = _private(BackendSpec("private-counting", factory))
    options = {"max_iter": 0, "fallback": "private-counting"}
    with pytest.raises(ConfigError, match="'batched': unknown fallback 'private-counting'"):
        sosbox.search(
            _bilinear(), _bilinear_theta(), BOX, backend="batched", backend_options=options, **FAST
        )
    result = sosbox.search(
        _bilinear(),
        _bilinear_theta(),
        BOX,
        backend="batched",
        backend_options=options,
        registry=registry,
        **FAST,
    )
    assert len(built) == 1 and built[0].problems > 0
    info = result.backend_info
    assert info["chosen"] == "batched+private-counting"
    assert info["fallback_problems"] == built[0].problems
    assert info["fallback_decided"] + info["fallback_undecided"] == built[0].problems
    assert info["fallback_decided"] > 0 and info["fallback_failed"] == 0
    assert result.contains(TRUTH)


def test_a_resolving_third_party_factory_gets_the_search_registry() -> None:
    seen: list[str] = []

    def wrapper(
        family: FamilyTemplate, options: Mapping[str, Any], resolve: BackendResolver
    ) -> Any:
        seen.append(options["inner"])
        return resolve(options["inner"])(family, {})

    registry = _private(
        BackendSpec("wrapper", wrapper, wants_resolver=True),  # type: ignore[arg-type]
        BackendSpec("private-counting", Counting),
    )
    result = sosbox.search(
        _bilinear(),
        _bilinear_theta(),
        BOX,
        backend="wrapper",
        backend_options={"inner": "private-counting"},
        registry=registry,
        **FAST,
    )
    assert seen == ["private-counting"]
    assert result.backend_info["chosen"] == "private-counting"
    assert result.contains(TRUTH)


def test_a_failing_fallback_is_counted_in_the_result() -> None:
    registry = _private(BackendSpec("private-raising", lambda family, options: Raising()))
    result = sosbox.search(
        _bilinear(),
        _bilinear_theta(),
        BOX,
        backend="batched",
        backend_options={"max_iter": 0, "fallback": "private-raising"},
        on_backend_error="undecided",
        registry=registry,
        **FAST,
    )
    info = result.backend_info
    assert info["chosen"] == "batched+private-raising"
    assert info["fallback_failed"] == info["fallback_problems"] > 0
    assert info["fallback_decided"] == 0
    assert result.stats.solver_errors >= info["fallback_failed"]
    assert result.contains(TRUTH)


# --------------------------------------------------------------------------
# auto reports its choice.


def test_the_result_names_the_backend_auto_chose() -> None:
    theta = range_parameters(ROBOTS, ranges(TRUTH, ROBOTS))
    separable = sosbox.search(range_family(2), theta, BOX, **FAST)
    assert separable.settings["backend"] == "auto"
    assert separable.backend_info == {"chosen": "separable"}
    mixed = sosbox.search(_bilinear(), _bilinear_theta(), BOX, **FAST)
    assert mixed.backend_info["chosen"] == "batched+clarabel"
    assert mixed.backend_info["fallback_failed"] == 0


def test_a_plain_backend_is_named_and_a_broken_describe_run_is_reported() -> None:
    class Odd(Counting, BackendBase):
        name = "odd"

        def describe_run(self) -> dict[str, Any]:
            raise KeyError("nope")

    registry = _private(BackendSpec("odd", Odd))
    result = sosbox.search(
        _bilinear(), _bilinear_theta(), BOX, backend="odd", registry=registry, **FAST
    )
    assert result.backend_info == {"chosen": "odd", "describe_run_error": "KeyError: 'nope'"}


def test_only_declared_capabilities_are_read() -> None:
    """Optional members count when declared by deriving from BackendBase, and are checked."""

    class Undeclared(Counting):  # the same members, not declared
        closed_form = True
        solver_errors = 7

        def describe_run(self) -> dict[str, Any]:
            return {"chosen": "nobody"}

    class Declared(Counting, BackendBase):
        solver_errors = 7

        def describe_run(self) -> dict[str, Any]:
            return {"calls": self.problems}

    class Junk(Counting, BackendBase):
        closed_form = 1  # type: ignore[assignment]
        solver_errors = -3

    template = range_family(2).template
    plain = Undeclared(template, {})
    assert not decides_by_closed_form(plain) and own_solver_errors(plain) == 0
    assert run_description(plain) == {"chosen": "private-counting"}
    declared = Declared(template, {})
    assert own_solver_errors(declared) == 7
    assert run_description(declared) == {"chosen": "private-counting", "calls": 0}
    assert (
        not decides_by_closed_form(Junk(template, {}))
        and own_solver_errors(Junk(template, {})) == 0
    )
    assert decides_by_closed_form(SeparableBackend())
    for backend in (Declared, Undeclared):
        result = sosbox.search(
            range_family(2),
            range_parameters(ROBOTS, ranges(TRUTH, ROBOTS)),
            BOX,
            backend="private",
            registry=_private(BackendSpec("private", backend)),
            **FAST,
        )
        assert result.stats.solver_errors == (7 if backend is Declared else 0)
        assert result.stats.solves > 0  # no fused closed form: the problems were sent


# --------------------------------------------------------------------------
# One option validator for every built-in backend.

BAD_TYPES = [
    ("batched", "max_iter", "3"),
    ("batched", "max_iter", 2.0),
    ("batched", "chunk_size", True),
    ("batched", "certify_threshold", float("nan")),
    ("batched", "dual_threshold", -1.0),
    ("batched", "fallback", 3),
    ("batched", "fallback_options", 3),
    ("auto", "max_iter", "many"),
    ("clarabel", "verbose", "yes"),
    ("clarabel", "time_limit", "5"),
    ("scs", "max_iters", 1.5),
    ("scs", "warm_start", 1),
    ("cvxpy", "rebuild", "no"),
    ("cvxpy", "solver", 7),
]


@pytest.mark.parametrize(("backend", "option", "value"), BAD_TYPES)
def test_a_wrong_type_is_refused_with_the_option_name(
    backend: str, option: str, value: Any
) -> None:
    with pytest.raises(ConfigError, match=rf"^backend '{backend}': option {option} must be"):
        sosbox.search(
            _bilinear(),
            _bilinear_theta(),
            BOX,
            backend=backend,
            backend_options={option: value},
            **FAST,
        )


@pytest.mark.parametrize("backend", ["batched", "scs"])
def test_an_unknown_option_is_named_with_the_valid_ones(backend: str) -> None:
    spec = get_registry().backends.get(backend)
    assert spec.options is not None
    valid = ", ".join(sorted(o.name for o in spec.options))
    with pytest.raises(ConfigError) as info:
        sosbox.search(
            _bilinear(),
            _bilinear_theta(),
            BOX,
            backend=backend,
            backend_options={"bogus": 1},
            **FAST,
        )
    assert str(info.value) == f"backend {backend!r}: unknown option 'bogus'; valid options: {valid}"


def test_pass_through_options_are_checked_by_the_solver_and_named() -> None:
    with pytest.raises(ConfigError, match=r"unknown option 'bogus'; valid options: .*tol_gap_abs"):
        sosbox.search(
            _bilinear(),
            _bilinear_theta(),
            BOX,
            backend="clarabel",
            backend_options={"bogus": 1},
            **FAST,
        )
    result = sosbox.search(
        _bilinear(),
        _bilinear_theta(),
        BOX,
        backend="clarabel",
        backend_options={"tol_gap_abs": 1e-9},
        **FAST,
    )
    assert result.contains(TRUTH)


def test_separable_takes_no_options() -> None:
    theta = range_parameters(ROBOTS, ranges(TRUTH, ROBOTS))
    with pytest.raises(ConfigError, match=r"^backend 'separable' takes no options, got x$"):
        sosbox.search(
            range_family(2), theta, BOX, backend="separable", backend_options={"x": 1}, **FAST
        )


def test_validate_options_fills_defaults_converts_and_passes_through() -> None:
    specs = (
        OptionSpec("steps", int, 10, "", 1),
        OptionSpec("tol", float, 1e-3, "", 0, True),
        OptionSpec("name", str),
    )
    values, extra = validate_options(
        "demo", specs, {"steps": np.int64(3), "tol": 1, "solver_knob": "x"}, passthrough=True
    )
    assert values == {"steps": 3, "tol": 1.0, "name": None}
    assert type(values["steps"]) is int and type(values["tol"]) is float
    assert extra == {"solver_knob": "x"}
    with pytest.raises(ConfigError, match=r"option steps must be an integer >= 1, got 0"):
        validate_options("demo", specs, {"steps": 0})
    with pytest.raises(ConfigError, match=r"option tol must be a number finite > 0, got inf"):
        validate_options("demo", specs, {"tol": float("inf")})
    with pytest.raises(ConfigError, match=r"options must be a table"):
        validate_options("demo", specs, [("steps", 1)])  # type: ignore[arg-type]


# --------------------------------------------------------------------------
# Capability flags.


def test_a_missing_required_module_is_a_backend_error_before_the_factory_runs() -> None:
    calls: list[int] = []

    def factory(family: FamilyTemplate, options: Mapping[str, Any]) -> Any:
        calls.append(1)
        return Counting(family, options)

    spec = BackendSpec("needy", factory, requires=("numpy", "sosbox_no_such_module"))
    assert spec.missing() == ("sosbox_no_such_module",)
    with pytest.raises(BackendError, match=r"^backend 'needy' needs the sosbox_no_such_module"):
        sosbox.search(
            _bilinear(), _bilinear_theta(), BOX, backend="needy", registry=_private(spec), **FAST
        )
    assert calls == []
    assert "requires: numpy, sosbox_no_such_module (not installed)" in spec.describe()


def test_separable_only_is_enforced_for_any_spec() -> None:
    spec = BackendSpec(
        "closed", lambda family, options: Counting(family, options), separable_only=True
    )
    with pytest.raises(ConfigError, match=r"^backend 'closed' needs a separable family"):
        sosbox.search(
            _bilinear(), _bilinear_theta(), BOX, backend="closed", registry=_private(spec), **FAST
        )


def test_the_built_in_specs_describe_their_options() -> None:
    backends = get_registry().backends
    batched = backends.get("batched").describe()
    assert batched.splitlines()[0] == backends.get("batched").description
    for name in ("max_iter", "chunk_size", "certify_threshold", "dual_threshold", "fallback"):
        assert f"\n    {name} (" in batched
    assert "max_iter (int >= 0, default 60)" in batched
    assert 'fallback (str, default "clarabel")' in backends.get("auto").describe()
    clarabel = backends.get("clarabel").describe()
    assert "requires: clarabel, scipy" in clarabel
    assert "other options: any other attribute of clarabel.DefaultSettings" in clarabel
    assert backends.get("separable").describe().endswith("options: none")
    undeclared = BackendSpec("legacy", Counting, "old style")  # type: ignore[arg-type]
    assert undeclared.describe() == "old style"


@pytest.mark.parametrize("off", [None, "none", ""])
def test_auto_fallback_can_be_switched_off(off: str | None) -> None:
    result = sosbox.search(
        _bilinear(), _bilinear_theta(), BOX, backend_options={"fallback": off}, **FAST
    )
    assert result.backend_info == {"chosen": "batched"}
