"""Range-only constraint families, declared with sympy and built lazily.

Unknown beacon position ``x in R^n`` (n = 2 or 3), robot position ``p`` and
measured range ``r``:

* ``range2d`` / ``range3d`` (the reference paper's model)::

      f(x; p, r) = r^2 - |x - p|^2 = 0

* ``range2d-bounded`` / ``range3d-bounded`` (bounded error ``e >= 0``: the
  beacon lies at a distance in ``[r - e, r + e]`` from the robot)::

      (r + e)^2 - |x - p|^2 >= 0   and   |x - p|^2 - r_lo^2 >= 0,
      r_lo = max(r - e, 0)

  The clamped lower radius ``r_lo`` is a parameter of its own, so both
  constraints stay polynomial in the parameters (exact verification works).

Every family is separable (no cross terms ``x_i x_j``), so the default ``auto``
backend decides it exactly in closed form.  Templates are built on first use
and cached per process.
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from sosbox.core.template import FamilyTemplate
    from sosbox.plugins.records import ConstraintFamilySpec

__all__ = [
    "FAMILY_NAMES",
    "build_family",
    "family_name",
    "family_parameters",
    "family_specs",
    "subtract_rounded_down",
]

_AXES = ("x", "y", "z")
FAMILY_NAMES = ("range2d", "range3d", "range2d-bounded", "range3d-bounded")


def family_name(dim: int, error_bound: float) -> str:
    """The family for ``dim`` unknowns: bounded-error when ``error_bound > 0``."""
    base = f"range{dim}d"
    return f"{base}-bounded" if error_bound > 0 else base


def family_parameters(
    positions: NDArray[np.float64], ranges: NDArray[np.float64], error_bound: float
) -> NDArray[np.float64]:
    """The ``(N, p)`` parameter rows of :func:`family_name` ``(dim, error_bound)``.

    ``(p_1, ..., p_n, r)`` for the equality model, ``(p_1, ..., p_n, r, e, r_lo)``
    with ``r_lo = max(r - e, 0)`` for the bounded-error model, ``r - e`` rounded
    down so that the band never excludes a distance the model allows.
    """
    pos = np.asarray(positions, dtype=np.float64)
    r = np.asarray(ranges, dtype=np.float64)
    if error_bound <= 0:
        return np.column_stack([pos, r])
    e = np.full_like(r, float(error_bound))
    return np.column_stack([pos, r, e, np.maximum(subtract_rounded_down(r, e), 0.0)])


def subtract_rounded_down(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a - b`` rounded toward minus infinity (the largest float ``<=`` the exact difference).

    Knuth's TwoSum gives the rounding error ``err = (a - b) - fl(a - b)`` exactly;
    where it is negative the rounded difference is one ulp too large.
    """
    diff = a - b
    virtual = diff - a
    err = (a - (diff - virtual)) - (b + virtual)
    return np.where(err < 0.0, np.nextafter(diff, -np.inf), diff)


@cache
def build_family(name: str) -> FamilyTemplate:
    """Build (once per process) the numeric template of the family ``name``."""
    import sympy

    from sosbox.symbolic.quadratic import ConstraintFamily

    if name not in FAMILY_NAMES:
        raise KeyError(name)
    dim = int(name[5])
    bounded = name.endswith("-bounded")
    x = sympy.symbols(_AXES[:dim])
    p = sympy.symbols([f"p{a}" for a in _AXES[:dim]])
    r, e, r_lo = sympy.symbols("r e r_lo")
    d2 = sum((xi - pi) ** 2 for xi, pi in zip(x, p, strict=True))
    if bounded:
        family = ConstraintFamily(
            name,
            x,
            (*p, r, e, r_lo),
            [((r + e) ** 2 - d2, "ge"), (d2 - r_lo**2, "ge")],
            description=_DESCRIPTIONS[name],
        )
    else:
        family = ConstraintFamily(
            name, x, (*p, r), [(r**2 - d2, "eq")], description=_DESCRIPTIONS[name]
        )
    return family.template


_DESCRIPTIONS = {
    "range2d": "range-only 2D: r^2 - |x - p|^2 = 0 (parameters px, py, r)",
    "range3d": "range-only 3D: r^2 - |x - p|^2 = 0 (parameters px, py, pz, r)",
    "range2d-bounded": "range 2D, bounded error: r - e <= |x - p| <= r + e (px py r e r_lo)",
    "range3d-bounded": "range 3D, bounded error: r - e <= |x - p| <= r + e (px py pz r e r_lo)",
}


def family_specs() -> list[ConstraintFamilySpec]:
    """The records the plugin registers (building nothing yet)."""
    from functools import partial

    from sosbox.plugins.records import ConstraintFamilySpec

    return [
        ConstraintFamilySpec(name, partial(build_family, name), _DESCRIPTIONS[name])
        for name in FAMILY_NAMES
    ]
