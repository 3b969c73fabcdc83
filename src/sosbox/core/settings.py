"""Search settings: defaults < TOML file < explicit overrides (command-line flags)."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from sosbox.core import suggest
from sosbox.core.numbers import in_range, positive
from sosbox.errors import ConfigError

__all__ = ["Settings", "load_toml"]

_VERIFY_MODES = ("margin", "exact")
_ON_BACKEND_ERROR = ("stop", "undecided")


@dataclass(frozen=True)
class Settings:
    """Every setting that affects a search result.

    Attributes
    ----------
    backend
        Name of the backend deciding positivity problems (``auto``: the closed
        form ``separable`` for separable families, otherwise ``batched`` with
        a Clarabel fallback).
    backend_options
        One table of options per backend name (``{"clarabel": {...}}``), or
        the chosen backend's options themselves; see
        :func:`sosbox.backends.options.options_for`.
    split, fallback_split
        Split strategy names; the fallback divides a box again when none of its
        primary children survives (``None`` or ``"none"`` disables it).
    outlier_fraction
        A box survives while at most ``floor(outlier_fraction * N)`` of the N
        measurements are certified inconsistent with it.
    min_size
        Boxes whose size (product of widths) is ``<= min_size`` are not split.
        With ``min_width``, the size is the product over the *size axes* only:
        the axes without a minimum width.
    min_width
        ``None`` (default), or one entry per unknown: a width ``w_k > 0`` below
        which axis ``k`` is not split, or ``None`` (``"none"``) for a size axis.
        A box is resolved when ``width_k <= w_k`` on every axis with a ``w_k``
        and its size over the size axes is ``<= min_size`` (no size axes: true).
    verify
        ``"margin"`` or ``"exact"`` certificate verification.
    max_boxes
        Guard: stop (and say so) once this many boxes have been evaluated.
    time_budget
        Guard: stop (and say so) after this many seconds; ``None`` for no limit.
        It also bounds each backend call: with a budget, calls run in a worker
        thread that is abandoned when the budget runs out.
    on_backend_error
        What a backend call that raises or returns a malformed answer does:
        ``"stop"`` (default) ends the search with a
        :class:`~sosbox.errors.BackendError` naming the backend and the
        exception; ``"undecided"`` leaves the call's pairs undecided (counted
        in ``stats.solver_errors``) and goes on.  Neither prunes anything.
        ``"stop"`` is the default because undecided pairs are never pruned: a
        backend failing on every call would silently give the initial box
        back, or huge boxes, as an "exhausted" search.
    record_explored
        Keep every surviving box of every level in the result (for figures).
    inner_boxes
        Keep a box on which at least ``N - b`` measurements are proven to hold
        whole, as an ``inside`` leaf, instead of splitting it down to
        ``min_size``: every point of it violates at most ``b`` measurements, so
        all its sub-boxes would survive.  The union of the leaves is the same
        either way; ``false`` gives the uniform paving of earlier versions.
    """

    backend: str = "auto"
    backend_options: Mapping[str, Any] = field(default_factory=dict)
    split: str = "quad"
    fallback_split: str | None = "offset"
    outlier_fraction: float = 0.0
    min_size: float = 0.01
    min_width: tuple[float | None, ...] | None = None
    verify: str = "margin"
    max_boxes: int = 2_000_000
    time_budget: float | None = None
    on_backend_error: str = "stop"
    record_explored: bool = False
    inner_boxes: bool = True

    def __post_init__(self) -> None:
        if self.fallback_split in ("", "none"):
            object.__setattr__(self, "fallback_split", None)
        for name in ("backend", "split"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ConfigError(f"{name} must be a name, got {value!r}")
        if self.fallback_split is not None and not isinstance(self.fallback_split, str):
            raise ConfigError(f"fallback_split must be a name or none, got {self.fallback_split!r}")
        for flag in ("record_explored", "inner_boxes"):
            if not isinstance(getattr(self, flag), bool):
                raise ConfigError(f"{flag} must be true or false, got {getattr(self, flag)!r}")
        if not isinstance(self.backend_options, Mapping):
            raise ConfigError("backend_options must be a table of option = value")
        object.__setattr__(self, "backend_options", dict(self.backend_options))
        in_range(self.outlier_fraction, "outlier_fraction", 0.0, 1.0, closed="[)", shown=_g)
        positive(self.min_size, "min_size", shown=_g, is_normal=True)
        object.__setattr__(self, "min_width", _min_widths(self.min_width))
        if self.verify not in _VERIFY_MODES:
            raise ConfigError(
                f"verify must be one of {', '.join(_VERIFY_MODES)}, got {self.verify!r}"
            )
        if (
            isinstance(self.max_boxes, bool)
            or not isinstance(self.max_boxes, int)
            or self.max_boxes < 1
        ):
            raise ConfigError(f"max_boxes must be a positive integer, got {self.max_boxes!r}")
        if self.time_budget is not None:
            positive(self.time_budget, "time_budget", bound="> 0 seconds", is_normal=True)
        if self.on_backend_error not in _ON_BACKEND_ERROR:
            raise ConfigError(
                f"on_backend_error must be one of {', '.join(_ON_BACKEND_ERROR)}, "
                f"got {self.on_backend_error!r}"
            )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "settings") -> Settings:
        """Settings from a mapping (a parsed TOML table); unknown keys are refused.

        Every error names ``source`` (the file).
        """
        try:
            return cls().updated(data, source=source)
        except ConfigError as exc:
            message = str(exc)
            raise ConfigError(
                message if message.startswith(source) else f"{source}: {message}"
            ) from None

    def updated(self, data: Mapping[str, Any], source: str = "overrides") -> Settings:
        """A copy with the entries of ``data`` applied.

        ``None`` is a value, not "unset": ``fallback_split=None`` disables the
        fallback and ``time_budget=None`` removes the time limit.  Callers that
        use None for "not given" (command-line flags) drop those entries first.
        """
        names = {f.name for f in fields(self)}
        unknown = sorted(set(data) - names)
        if unknown:
            head = f"{source}: unknown setting {unknown[0]!r}"
            rest = f"valid settings: {', '.join(sorted(names))}"
            raise ConfigError(suggest.unknown_name(head, unknown[0], names, rest))
        try:
            return replace(self, **dict(data))
        except TypeError as exc:  # pragma: no cover - replace() rejects only unknown names
            raise ConfigError(f"{source}: {exc}") from None

    def budget(self, n_measurements: int) -> int:
        """Number of certified-inconsistent measurements a surviving box may have."""
        return math.floor(self.outlier_fraction * n_measurements + 1e-9)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary of every setting."""
        d = asdict(self)
        d["backend_options"] = dict(self.backend_options)
        if self.min_width is not None:
            d["min_width"] = list(self.min_width)
        return d


def _g(value: Any) -> str:
    return f"{float(value):g}"


def _min_widths(value: object) -> tuple[float | None, ...] | None:
    """``min_width`` as a tuple of positive finite widths and ``None`` (``"none"`` too)."""
    if value is None:
        return None
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Iterable):
        raise ConfigError(
            f"min_width must be a list with one width (or none) per unknown, got {value!r}"
        )
    widths: list[float | None] = []
    for k, entry in enumerate(value):
        if entry is None or entry == "none":
            widths.append(None)
            continue
        what = f"min_width[{k}]"
        widths.append(positive(entry, what, bound="> 0 (or none)", shown=_g, is_normal=True))
    if not widths:
        raise ConfigError("min_width must have one entry per unknown, got an empty list")
    return tuple(widths)


def load_toml(
    path: str | Path, sections: Iterable[str] = ()
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read a TOML settings file.

    Returns ``(search, extra)``: the top-level search settings (with the
    ``[backend_options]`` table) and the tables named in ``sections``, which
    belong to plugins (for example ``[map]``).  Other tables are refused.
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read config file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{p}: not a TOML file: byte {exc.start} is not UTF-8 text ({exc.reason})"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: invalid TOML ({exc})") from None
    allowed = set(sections)
    extra = {k: data.pop(k) for k in list(data) if k in allowed}
    for key, value in extra.items():
        if not isinstance(value, dict):
            raise ConfigError(f"{p}: [{key}] must be a table")
    Settings.from_mapping(data, source=str(p))
    return data, extra
