"""Range models: how a measured range constrains a beacon.

A :class:`RangeModel` owns everything the search needs to know about one
measurement model: the sympy families it registers (one per dimension), the
parameter rows of a beacon's measurements, the unknowns besides the beacon
position with their default intervals, the default initial box, and how a
searched box is reported (position box and the intervals of the extra
unknowns).  Two models exist:

* :class:`ExactRange` (the reference paper's): ``r^2 - |x - p|^2 = 0``;
* :class:`BoundedError`: the beacon lies at a distance in ``[r - e, r + e]``.

A new model is one subclass and its :class:`ModelKind` record (a module of its
own can hold both), listed in :data:`sosbox_range.models.registry.MODELS`; its
families are then registered with sosbox, ``--model`` offers it and
:func:`~sosbox_range.mapping.search.map_beacon` searches with it when
:class:`~sosbox_range.mapping.options.MapOptions` carries it.

The sympy declarations (:meth:`RangeModel.declare`) define the families, but
the numeric templates are built from their Gram coefficient tables,
pre-generated into :mod:`sosbox_range.models.generated_families` (``python -m
sosbox_range.models.generate`` after changing a declaration), so using a family
needs no sympy.  A family without tables there is derived with sympy.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sosbox.plugin_api import ConfigError, non_negative, normal, positive
from sosbox_range.models.bounds import default_box

if TYPE_CHECKING:
    from sosbox.plugin_api import ConstraintFamily, FamilyTemplate

__all__ = [
    "RANGE",
    "SCALE",
    "BoundedError",
    "ExactRange",
    "ModelKind",
    "RangeModel",
    "ScaledRange",
    "Unknown",
    "model_for",
    "subtract_rounded_down",
]

FloatArray = NDArray[np.float64]
Corners = tuple[tuple[float, ...], tuple[float, ...]]
_AXES = ("x", "y", "z")
DIMS = (2, 3)
#: Default width of ``s`` below which the scale model does not split it.
DEFAULT_SCALE_RESOLUTION = 0.002


@dataclass(frozen=True)
class Unknown:
    """An unknown besides the beacon position, searched over ``interval`` by default."""

    name: str
    interval: tuple[float, float]


@dataclass(frozen=True)
class RangeModel(ABC):
    """A measurement model: families, parameter rows, unknowns and default box.

    The searched unknowns are the beacon position (``dim`` axes) followed by
    :attr:`extra_unknowns`; a box has ``dim + len(extra_unknowns)`` axes.
    """

    #: Short name (``exact``, ``bounded``, ``scaled``).
    name: ClassVar[str]
    #: What follows ``range2d`` / ``range3d`` in the family names (``""``, ``"-bounded"``).
    family_suffix: ClassVar[str]

    @property
    def extra_unknowns(self) -> tuple[Unknown, ...]:
        """Unknowns after the position axes, with their default intervals (none here)."""
        return ()

    @property
    def error_bound(self) -> float:
        """Half-width ``e`` of the error band (0: exact ranges)."""
        return 0.0

    @classmethod
    def family_for(cls, dim: int) -> str:
        """The registered family name of this model in ``dim`` dimensions."""
        return f"range{dim}d{cls.family_suffix}"

    @classmethod
    @abstractmethod
    def describe(cls, dim: int) -> str:
        """One line on the family of ``dim`` dimensions (shown by ``sosbox plugins``)."""

    @classmethod
    @abstractmethod
    def declare(cls, dim: int) -> ConstraintFamily:
        """The sympy declaration of the family of ``dim`` dimensions."""

    @abstractmethod
    def parameters(self, positions: FloatArray, ranges: FloatArray) -> FloatArray:
        """The ``(N, p)`` parameter rows of the measurements, in the family's order."""

    def axes(self, dim: int, n_parameters: int) -> tuple[int | None, ...]:
        """Which axis each parameter column is a coordinate of (None: unmoved by a translation).

        The robot position comes first in every range family; ranges, error
        bounds and the like do not change when the origin moves.
        """
        return (*range(dim), *(None,) * (n_parameters - dim))

    def family(self, dim: int) -> str:
        """The family searched for a beacon measured in ``dim`` dimensions."""
        return self.family_for(dim)

    @classmethod
    def template(cls, dim: int) -> FamilyTemplate:
        """The numeric template of the family of ``dim`` dimensions (built once per process).

        Built from the pre-generated tables, without sympy; the same as
        ``cls.declare(dim).template`` up to rounding (see :mod:`sosbox.core.polynomial`).
        """
        return _template(cls, dim)

    @classmethod
    def family_names(cls) -> tuple[str, ...]:
        """Every family the model registers (2D, 3D)."""
        return tuple(cls.family_for(d) for d in DIMS)

    def reach(self, ranges: FloatArray) -> FloatArray:
        """The largest distance from the robot each measurement allows."""
        return np.asarray(ranges, dtype=np.float64) + self.error_bound

    def default_box(
        self, positions: FloatArray, ranges: FloatArray, budget: int
    ) -> tuple[FloatArray, FloatArray]:
        """A box holding every point consistent with all but ``budget`` measurements."""
        lo, hi = default_box(positions, self.reach(ranges), budget)
        return self.with_unknowns(lo, hi)

    def with_unknowns(self, lo: ArrayLike, hi: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """A position box ``(lo, hi)`` extended by the extra unknowns' default intervals."""
        extra_lo = [u.interval[0] for u in self.extra_unknowns]
        extra_hi = [u.interval[1] for u in self.extra_unknowns]
        return (
            np.concatenate([np.asarray(lo, dtype=np.float64), extra_lo]),
            np.concatenate([np.asarray(hi, dtype=np.float64), extra_hi]),
        )

    def split(self, corners: Corners) -> tuple[Corners, dict[str, tuple[float, float]]]:
        """A searched box as the beacon's position box and the extra unknowns' intervals."""
        n = len(corners[0]) - len(self.extra_unknowns)
        lo, hi = corners
        extras = {u.name: (lo[n + k], hi[n + k]) for k, u in enumerate(self.extra_unknowns)}
        return (tuple(lo[:n]), tuple(hi[:n])), extras

    def min_width(self, dim: int) -> tuple[float | None, ...] | None:
        """The search's per-axis resolution (``Settings.min_width``) in ``dim`` dimensions.

        None (here): every axis is a size axis, ``min_size`` is the product of
        all widths.  A model with extra unknowns gives them a width, so that
        ``min_size`` stays the position area (volume).
        """
        return None

    def to_dict(self) -> dict[str, Any]:
        """The model's entries of the JSON ``settings``."""
        return {"error_bound": self.error_bound}


@dataclass(frozen=True)
class ExactRange(RangeModel):
    """The reference paper's model: ``f(x; p, r) = r^2 - |x - p|^2 = 0``."""

    name: ClassVar[str] = "exact"
    family_suffix: ClassVar[str] = ""

    @classmethod
    def describe(cls, dim: int) -> str:
        params = ", ".join(f"p{a}" for a in _AXES[:dim])
        return f"range-only {dim}D: r^2 - |x - p|^2 = 0 (parameters {params}, r)"

    @classmethod
    def declare(cls, dim: int) -> ConstraintFamily:
        return _declare(cls, dim, "r", lambda d2, r: [(r**2 - d2, "eq")])

    def parameters(self, positions: FloatArray, ranges: FloatArray) -> FloatArray:
        """``(p_1, ..., p_n, r)`` per measurement."""
        pos = np.asarray(positions, dtype=np.float64)
        return np.column_stack([pos, np.asarray(ranges, dtype=np.float64)])


@dataclass(frozen=True)
class _ErrorBand(RangeModel):
    """A model whose ranges hold within an error band of half-width ``bound``."""

    bound: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "bound", _check_bound(self.bound))

    @property
    def error_bound(self) -> float:
        return self.bound

    def _columns(
        self, positions: FloatArray, ranges: FloatArray, bands: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The robot positions, the ranges and the bound per range (``bands``, else the
        model's), as float arrays."""
        r = np.asarray(ranges, dtype=np.float64)
        e = np.full_like(r, self.bound) if bands is None else np.asarray(bands, dtype=np.float64)
        if e.shape != r.shape or not np.all(e >= 0):
            raise ValueError("bands must hold one number >= 0 per range")
        return np.asarray(positions, dtype=np.float64), r, e


@dataclass(frozen=True)
class BoundedError(_ErrorBand):
    """Bounded error ``e``: the beacon lies at a distance in ``[r - e, r + e]``.

    As constraints, ``(r + e)^2 - |x - p|^2 >= 0`` and ``|x - p|^2 - r_lo^2 >= 0`` with
    ``r_lo = max(r - e, 0)``, a parameter of its own so that both constraints
    stay polynomial in the parameters (exact verification works).
    """

    name: ClassVar[str] = "bounded"
    family_suffix: ClassVar[str] = "-bounded"

    @classmethod
    def describe(cls, dim: int) -> str:
        params = " ".join(f"p{a}" for a in _AXES[:dim])
        return f"range {dim}D, bounded error: r - e <= |x - p| <= r + e ({params} r e r_lo)"

    @classmethod
    def declare(cls, dim: int) -> ConstraintFamily:
        return _declare(
            cls,
            dim,
            "r e r_lo",
            lambda d2, r, e, r_lo: [((r + e) ** 2 - d2, "ge"), (d2 - r_lo**2, "ge")],
        )

    def parameters(
        self, positions: FloatArray, ranges: FloatArray, bands: FloatArray | None = None
    ) -> FloatArray:
        """``(p_1, ..., p_n, r, e, r_lo)``, ``r - e`` rounded down so that the band
        never excludes a distance the model allows; ``bands``: a band per range."""
        pos, r, e = self._columns(positions, ranges, bands)
        return np.column_stack([pos, r, e, np.maximum(subtract_rounded_down(r, e), 0.0)])


@dataclass(frozen=True)
class ScaledRange(_ErrorBand):
    """Ranges read with an unknown scale ``s``: ``|s r - |x - p|| <= e``, unknowns ``(x, s)``.

    Per measurement, with parameters ``(p, r, e, a, b)``::

        upper:  (s r + e)^2 - |x - p|^2 >= 0
        lower:  |x - p|^2 - (a s - b)^2 >= 0,   (a, b) = (r, e) or (0, 0)

    The upper constraint follows from ``|x - p| <= s r + e`` for every ``s``
    (both sides are then ``>= 0``).  The lower one squares ``|x - p| >= s r -
    e``, which holds only where ``s r - e >= 0``: close to the beacon (``|x -
    p| < e``) the band allows ``s r - e < 0`` and ``(s r - e)^2`` may exceed
    ``|x - p|^2``.  So ``(a, b) = (r, e)`` only for measurements with ``r
    s_min >= e`` (checked with the product rounded down), which makes ``s r - e
    >= 0`` on every box of the scale interval ``[s_min, s_max]``; the others
    get ``(0, 0)``, the trivially true ``|x - p|^2 >= 0``.  No parameter is
    computed, so no rounding enters the constraints.  With ``e = 0`` it is the
    exact scaled model ``s r = |x - p|``.

    The parameters are sound only for boxes with ``s >= s_min``; the search
    never leaves the initial interval.

    ``scale_resolution`` is the width below which ``s`` is not split
    (:meth:`min_width`); ``min_size`` then bounds the position area (volume).
    """

    scale_interval: tuple[float, float] = (0.8, 1.2)
    scale_resolution: float = DEFAULT_SCALE_RESOLUTION
    name: ClassVar[str] = "scaled"
    family_suffix: ClassVar[str] = "-scale"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "scale_interval", _check_scale(self.scale_interval))
        object.__setattr__(self, "scale_resolution", _check_resolution(self.scale_resolution))

    @property
    def extra_unknowns(self) -> tuple[Unknown, ...]:
        """The scale ``s`` over :attr:`scale_interval`."""
        return (Unknown("s", self.scale_interval),)

    @classmethod
    def describe(cls, dim: int) -> str:
        params = " ".join(f"p{a}" for a in _AXES[:dim])
        return (
            f"range {dim}D, unknown scale s: s r - e <= |x - p| <= s r + e "
            f"(unknowns {', '.join(_AXES[:dim])}, s; {params} r e a b)"
        )

    @classmethod
    def declare(cls, dim: int) -> ConstraintFamily:
        import sympy

        s = sympy.Symbol("s")
        return _declare(
            cls,
            dim,
            "r e a b",
            lambda d2, r, e, a, b: [((s * r + e) ** 2 - d2, "ge"), (d2 - (a * s - b) ** 2, "ge")],
            extra_unknowns=(s,),
        )

    def parameters(
        self, positions: FloatArray, ranges: FloatArray, bands: FloatArray | None = None
    ) -> FloatArray:
        """``(p_1, ..., p_n, r, e, a, b)``: ``(a, b) = (r, e)`` where ``r s_min >= e``, else 0;
        ``bands``: a band per range."""
        pos, r, e = self._columns(positions, ranges, bands)
        valid = self.lower_valid(r) if bands is None else self.lower_valid_for(r, e)
        return np.column_stack([pos, r, e, np.where(valid, r, 0.0), np.where(valid, e, 0.0)])

    def lower_valid(self, ranges: FloatArray) -> NDArray[np.bool_]:
        """Where ``r s_min - e >= 0`` holds exactly (``fl(r s_min)`` one ulp down is ``<=`` it)."""
        return self.lower_valid_for(ranges, self.bound)

    def lower_valid_for(self, ranges: FloatArray, bands: FloatArray | float) -> NDArray[np.bool_]:
        """:meth:`lower_valid` with a band per range."""
        product = np.asarray(ranges, dtype=np.float64) * self.scale_interval[0]
        return np.asarray(np.nextafter(product, -np.inf) >= bands)

    def reach(self, ranges: FloatArray) -> FloatArray:
        """``s_max r + e``, rounded up: ``|x - p| <= s r + e <= s_max r + e``."""
        r = np.asarray(ranges, dtype=np.float64)
        product = np.nextafter(r * self.scale_interval[1], np.inf)
        return np.asarray(np.nextafter(product + self.bound, np.inf))

    def min_width(self, dim: int) -> tuple[float | None, ...]:
        """The position axes are size axes; ``s`` stops at :attr:`scale_resolution`."""
        return (*(None,) * dim, self.scale_resolution)

    def to_dict(self) -> dict[str, Any]:
        return {
            "error_bound": self.bound,
            "model": self.name,
            "scale": list(self.scale_interval),
            "scale_resolution": self.scale_resolution,
        }


def _check_bound(e: Any) -> float:
    wanted = "a finite number >= 0"
    return non_negative(e, "error_bound", wanted=wanted, bound=wanted, is_normal=True)


def _check_resolution(w: Any) -> float:
    wanted = "a finite number > 0"
    return positive(w, "scale_resolution", wanted=wanted, bound=wanted, is_normal=True)


def _check_scale(interval: Any) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in interval)
    except (TypeError, ValueError):
        raise ConfigError(f"scale_interval must be a pair (lo, hi), got {interval!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ConfigError(f"scale_interval must satisfy 0 < lo < hi (finite), got {interval!r}")
    return normal(lo, "scale_interval: lo"), hi


@cache
def _template(model: type[RangeModel], dim: int) -> FamilyTemplate:
    """The family's template from its pre-generated tables, or derived by sympy without them."""
    from sosbox import polynomial_family
    from sosbox_range.models.generated_families import FAMILIES

    name = model.family_for(dim)
    tables = FAMILIES.get(name)
    if tables is None:
        return model.declare(dim).template
    return polynomial_family(name, description=model.describe(dim), **tables)


def _declare(
    model: type[RangeModel],
    dim: int,
    names: str,
    constraints: Callable[..., list[tuple[Any, str]]],
    extra_unknowns: tuple[Any, ...] = (),
) -> ConstraintFamily:
    """The family of ``model`` in ``dim`` dimensions, parameters the robot position and ``names``.

    ``constraints(d2, *symbols of names)`` gives the ``(expression, kind)`` pairs,
    ``d2`` being ``|x - p|^2``; the unknowns are the position and ``extra_unknowns``.
    """
    import sympy

    from sosbox.plugin_api import ConstraintFamily

    x = sympy.symbols(_AXES[:dim])
    p = sympy.symbols([f"p{a}" for a in _AXES[:dim]])
    d2 = sum((xi - pi) ** 2 for xi, pi in zip(x, p, strict=True))
    extra = sympy.symbols(names, seq=True)
    return ConstraintFamily(
        model.family_for(dim),
        (*x, *extra_unknowns),
        (*p, *extra),
        constraints(d2, *extra),
        description=model.describe(dim),
    )


def subtract_rounded_down(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a - b`` rounded toward minus infinity (the largest float ``<=`` the exact difference).

    Knuth's TwoSum gives the rounding error ``err = (a - b) - fl(a - b)`` exactly;
    where it is negative the rounded difference is one ulp too large.
    """
    diff = a - b
    virtual = diff - a
    err = (a - (diff - virtual)) - (b + virtual)
    return np.where(err < 0.0, np.nextafter(diff, -np.inf), diff)


def model_for(error_bound: float) -> RangeModel:
    """The model an error bound selects: bounded error when ``error_bound > 0``."""
    return BoundedError(float(error_bound)) if error_bound > 0 else ExactRange()


@dataclass(frozen=True)
class ModelKind:
    """A ``--model`` choice (an entry of :data:`sosbox_range.models.registry.MODELS`).

    Attributes
    ----------
    name
        The ``--model`` choice (``[map] model``).
    help
        What it assumes of the ranges (``--model`` help).
    classes
        The :class:`RangeModel` classes it searches with; their families are
        registered with sosbox.
    """

    name: str
    help: str
    classes: tuple[type[RangeModel], ...]


#: ``range``: exact ranges, or bounded error with ``--error-bound`` (:func:`model_for`).
RANGE = ModelKind("range", "exact, or bounded with --error-bound", (ExactRange, BoundedError))
#: ``scale``: :class:`ScaledRange`.
SCALE = ModelKind(
    "scale", "an unknown range scale s searched with the position, |s r - d| <= E", (ScaledRange,)
)
