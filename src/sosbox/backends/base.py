"""The backend contract.

A backend receives ``(K, n+1, n+1)`` Gram matrices ``P`` of polynomials ``p`` in
box-normalised coordinates and answers, for each, whether it found multipliers
``sigma >= 0, eps > 0`` with ``P + diag(sigma, -eps - sum(sigma))`` positive
definite (see :mod:`sosbox.core.certificate`).  It never prunes anything itself:
the engine checks every answer (:func:`~sosbox.core.decisions.checked_decisions`)
and verifies every multiplier it returns before using it.  An exception from
``decide`` stops the search with a :class:`~sosbox.errors.BackendError` or
leaves the batch undecided (setting ``on_backend_error``).  With a
``time_budget``, ``decide`` runs in a worker thread (one per search, not the
one that built the backend) and is abandoned at the deadline.

A backend needs only ``name`` and ``decide``.  Its optional capabilities are
declared by deriving from :class:`BackendBase`, whose members default to "not
used": ``closed_form``, ``solver_errors`` and ``describe_run``.  The engine
reads them through :func:`decides_by_closed_form`, :func:`own_solver_errors`
and :func:`run_description`, which check what a backend declares before using
it; a backend that does not derive from :class:`BackendBase` has the defaults.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, cast, runtime_checkable

import numpy as np

from sosbox.backends.options import OptionSpec
from sosbox.core.box import FloatArray
from sosbox.core.decisions import Decisions
from sosbox.core.suggest import unknown_name
from sosbox.core.template import FamilyTemplate
from sosbox.errors import BackendError, ConfigError, SosboxError

__all__ = [
    "Backend",
    "BackendBase",
    "BackendFactory",
    "BackendResolver",
    "BackendSpec",
    "SpecTable",
    "backend_failure",
    "backend_label",
    "backend_name",
    "build_backend",
    "decides_by_closed_form",
    "fallback_factory",
    "own_solver_errors",
    "registry_resolver",
    "run_description",
]


@runtime_checkable
class Backend(Protocol):
    """Decides batches of positivity problems (the optional members: :class:`BackendBase`)."""

    name: str

    def decide(self, problems: FloatArray) -> Decisions:
        """Decide ``p_k > 0 on [-1, 1]^n`` for each Gram matrix ``problems[k]``."""
        ...


class BackendBase:
    """Optional base class of a backend: its declared capabilities, with their defaults.

    A backend derives from it to declare any of these (the others keep
    their defaults); the engine checks each before using it.

    Attributes
    ----------
    closed_form
        ``True`` when the backend decides by
        :func:`sosbox.core.closed_form.separable_certificates` and nothing else
        (the ``separable`` backend): for a separable family and ``"margin"``
        verification the engine then evaluates that closed form itself, fused
        with the verification of its certificates, instead of building and
        sending the problems (same verdicts, same certificates).
    solver_errors
        Solves that raised so far (each left its problem undecided); added
        to ``SearchStats.solver_errors``.
    """

    name: str = ""
    closed_form: ClassVar[bool] = False
    solver_errors: int = 0

    def describe_run(self) -> Mapping[str, Any]:
        """What the backend did during the search (JSON-ready), for ``backend_info``.

        E.g. which backend really decided (key ``chosen``) and fallback
        counts; :func:`run_description` copies it into the result.
        """
        return {}


BackendFactory = Callable[[FamilyTemplate, Mapping[str, Any]], Backend]


class SpecTable(Protocol):
    """The registered backend records (``registry.backends``)."""

    def get(self, name: str) -> Any:
        """The record registered as ``name`` (an error naming the choices otherwise)."""
        ...

    def __contains__(self, name: object) -> bool: ...

    def names(self) -> list[str]:
        """The usable names, sorted."""
        ...


class BackendResolver(Protocol):
    """``resolve(name)``: a factory building the backend registered as ``name``.

    Resolvers are built by the core over the running search's registry
    (:func:`registry_resolver`); the backend it builds is checked like the
    search's own.
    """

    def __call__(self, name: str) -> BackendFactory: ...

    def __contains__(self, name: object) -> bool:
        """Whether ``name`` is registered."""
        ...

    def solvers(self) -> list[str]:
        """The registered backends a fallback may name, sorted.

        Those that build no fallback themselves (no ``wants_resolver``) and
        apply to every family (not ``separable_only``).
        """
        ...


@dataclass(frozen=True)
class BackendSpec:
    """A named backend factory and what it needs (what the plugin hook registers).

    ``factory(family, options)`` builds a backend for one search; it raises
    :class:`~sosbox.errors.ConfigError` when the backend does not apply to the
    family (or an option is invalid) and :class:`~sosbox.errors.BackendError`
    when its solver is missing or broken.

    Attributes
    ----------
    options
        The declared options (for ``sosbox plugins``, the docs and
        :func:`~sosbox.backends.options.validate_options`); ``()`` for none,
        ``None`` (the default) when not declared.
    passthrough
        Where undeclared options go, checked there (e.g. "any attribute of
        clarabel.DefaultSettings"); empty when they are refused.
    check
        ``check(options)`` raises :class:`~sosbox.errors.ConfigError` for an
        invalid option without building the backend (the pass-through ones
        included, where it can); every ``[backend_options.NAME]`` table is
        checked this way, whichever backend a search uses.  None: the
        declared options only.
    requires
        Modules the backend imports; a missing one is a BackendError before
        the factory runs.
    separable_only
        The backend applies to separable families only (ConfigError otherwise).
    wants_resolver
        The factory is called as ``factory(family, options, resolve=resolve)``,
        ``resolve`` a :data:`BackendResolver` over the search's registry (to
        build a fallback by name).
    """

    name: str
    factory: BackendFactory
    description: str = ""
    options: tuple[OptionSpec, ...] | None = None
    passthrough: str = ""
    requires: tuple[str, ...] = ()
    separable_only: bool = False
    wants_resolver: bool = False
    check: Callable[[Mapping[str, Any]], None] | None = None

    def missing(self) -> tuple[str, ...]:
        """The modules of ``requires`` that cannot be imported."""
        return _missing(self.requires)

    def describe(self) -> str:
        """The description, then one indented line per requirement, restriction and option."""
        lines = [self.description or self.name]
        if self.requires:
            missing = set(self.missing())
            needs = [f"{m} (not installed)" if m in missing else m for m in self.requires]
            lines.append(f"  requires: {', '.join(needs)}")
        if self.separable_only:
            lines.append("  separable families only")
        if self.options:
            lines.append("  options:")
            lines.extend(f"    {option.describe()}" for option in self.options)
        elif self.options is not None and not self.passthrough:
            lines.append("  options: none")
        if self.passthrough:
            lines.append(f"  other options: {self.passthrough}")
        return "\n".join(lines)


def _missing(modules: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(module for module in modules if not _importable(module))


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def backend_name(backend: object) -> str:
    """The backend's ``name`` (its class name when ``name`` is no string)."""
    name = getattr(backend, "name", None)
    return name if isinstance(name, str) and name else type(backend).__name__


def backend_label(backend: object) -> str:
    """``backend 'name'`` for messages (the class name when ``name`` is no string)."""
    return f"backend {backend_name(backend)!r}"


def backend_failure(who: str, exc: Exception) -> BackendError:
    """One-line error for an exception a backend's ``decide`` raised.

    A :class:`~sosbox.errors.BackendError` that already names a backend
    (``backend '...``) is kept; anything else is wrapped with ``who`` and the
    exception's type.
    """
    if isinstance(exc, BackendError) and str(exc).startswith("backend '"):
        return exc
    detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return BackendError(f"{who} failed: {detail}")


def build_backend(
    spec: BackendSpec, family: FamilyTemplate, options: Mapping[str, Any], table: SpecTable
) -> Backend:
    """Build ``spec``'s backend for ``family``; fallbacks are looked up in ``table``.

    ``spec`` may be any record with ``name`` and ``factory`` (the other
    fields default as in :class:`BackendSpec`).  A factory that raises
    anything but a :class:`~sosbox.errors.SosboxError`, or returns an object
    without a ``decide`` method, is a :class:`~sosbox.errors.BackendError`
    naming the backend.
    """
    name = spec.name
    _check_applies(spec, family)
    factory = cast(Callable[..., Any], spec.factory)
    try:
        if getattr(spec, "wants_resolver", False):
            backend = factory(family, options, resolve=registry_resolver(table))
        else:
            backend = factory(family, options)
    except SosboxError:
        raise
    except Exception as exc:
        raise BackendError(
            f"backend {name!r}: its factory raised {type(exc).__name__}: {exc}"
        ) from exc
    if not callable(getattr(backend, "decide", None)):
        raise BackendError(
            f"backend {name!r}: its factory returned {type(backend).__name__!r}, "
            "which has no decide() method"
        )
    return cast(Backend, backend)


def _check_applies(spec: BackendSpec, family: FamilyTemplate) -> None:
    """BackendError for a missing required module, ConfigError for a family it refuses."""
    missing = _missing(tuple(getattr(spec, "requires", ())))
    if missing:
        raise BackendError(
            f"backend {spec.name!r} needs the {', '.join(missing)} package(s), not installed"
        )
    if getattr(spec, "separable_only", False) and not family.separable:
        raise ConfigError(
            f"backend {spec.name!r} needs a separable family; {family.name!r} has cross terms"
        )


def registry_resolver(table: SpecTable) -> BackendResolver:
    """A :class:`BackendResolver` building the backends of ``table`` with :func:`build_backend`."""
    return _RegistryResolver(table)


@dataclass(frozen=True)
class _RegistryResolver:
    table: SpecTable

    def __call__(self, name: str) -> BackendFactory:
        spec = self.table.get(name)
        table = self.table

        def factory(family: FamilyTemplate, options: Mapping[str, Any]) -> Backend:
            return build_backend(spec, family, options, table)

        return factory

    def __contains__(self, name: object) -> bool:
        return name in self.table

    def solvers(self) -> list[str]:
        specs = ((name, self.table.get(name)) for name in self.table.names())
        return [
            name
            for name, spec in specs
            if not getattr(spec, "wants_resolver", False)
            and not getattr(spec, "separable_only", False)
        ]


#: Backends that build a fallback themselves: naming one as a fallback would recurse.
_RECURSIVE = ("auto", "batched")


def fallback_factory(
    who: str, name: str | None, resolve: BackendResolver | None
) -> BackendFactory | None:
    """The factory of the fallback ``name`` (None for no fallback), checked for ``who``.

    Raises
    ------
    ConfigError
        ``name`` would recurse, is not registered (the message lists
        :meth:`BackendResolver.solvers`, with a did-you-mean), or there is no
        registry to look it up in (``resolve`` is None: the factory was called
        directly; :func:`sosbox.api.make_backend` passes one).
    """
    if name is None or name in ("", "none"):
        return None
    if name in _RECURSIVE:
        raise ConfigError(f"{who}: fallback {name!r} would recurse")
    if resolve is None:
        raise ConfigError(
            f"{who}: fallback {name!r} needs a registry to look it up "
            "(build the backend with make_backend or sosbox.search)"
        )
    if name not in resolve:
        solvers = resolve.solvers()
        rest = f"choose one of {', '.join(solvers)} or 'none'" if solvers else "choose 'none'"
        raise ConfigError(unknown_name(f"{who}: unknown fallback {name!r}", name, solvers, rest))
    return resolve(name)


def decides_by_closed_form(backend: Backend) -> bool:
    """Whether ``backend`` declares :attr:`BackendBase.closed_form` (exactly ``True``)."""
    return isinstance(backend, BackendBase) and backend.closed_form is True


def own_solver_errors(backend: Backend) -> int:
    """The backend's declared :attr:`BackendBase.solver_errors` (0 unless a count >= 0)."""
    if not isinstance(backend, BackendBase):
        return 0
    count = backend.solver_errors
    valid = isinstance(count, int | np.integer) and not isinstance(count, bool) and count >= 0
    return int(count) if valid else 0


def run_description(backend: Backend) -> dict[str, Any]:
    """``{"chosen": name, **backend.describe_run()}``, for the result.

    A ``describe_run`` that raises or returns no mapping is reported, not raised:
    the search's answer does not depend on it.
    """
    info: dict[str, Any] = {"chosen": backend_name(backend)}
    if isinstance(backend, BackendBase):
        try:
            info.update(dict(backend.describe_run()))
        except Exception as exc:
            info["describe_run_error"] = f"{type(exc).__name__}: {exc}"
    return info
