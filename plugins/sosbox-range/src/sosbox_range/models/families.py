"""The range-only constraint families, registered with sosbox and built lazily.

Every :class:`~sosbox_range.models.range_models.RangeModel` of
:data:`~sosbox_range.models.registry.MODEL_CLASSES`
declares one family per dimension:

* ``range2d`` / ``range3d`` (:class:`~sosbox_range.models.range_models.ExactRange`)::

      f(x; p, r) = r^2 - |x - p|^2 = 0

* ``range2d-bounded`` / ``range3d-bounded``
  (:class:`~sosbox_range.models.range_models.BoundedError`, error ``e >= 0``)::

      (r + e)^2 - |x - p|^2 >= 0   and   |x - p|^2 - r_lo^2 >= 0,
      r_lo = max(r - e, 0)

* ``range2d-scale`` / ``range3d-scale`` (:class:`~sosbox_range.models.range_models.ScaledRange`,
  unknowns ``(x, s)``, the scale ``s`` in ``[s_min, s_max]``, ``s_min > 0``)::

      (s r + e)^2 - |x - p|^2 >= 0   and   |x - p|^2 - (a s - b)^2 >= 0,
      (a, b) = (r, e) if r s_min >= e, else (0, 0)

Every family is separable (no cross terms ``x_i x_j``), so the default ``auto``
backend decides it exactly in closed form.  Templates are built on first use,
from the pre-generated tables of :mod:`sosbox_range.models.generated_families`
(no sympy), and cached per process.
"""

from __future__ import annotations

from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from sosbox_range.models.range_models import model_for, subtract_rounded_down
from sosbox_range.models.registry import MODEL_CLASSES, owner_of

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from sosbox.plugin_api import ConstraintFamilySpec, FamilyTemplate

__all__ = [
    "FAMILY_NAMES",
    "build_family",
    "family_name",
    "family_parameters",
    "family_specs",
    "subtract_rounded_down",
]

FAMILY_NAMES = tuple(name for model in MODEL_CLASSES for name in model.family_names())


def family_name(dim: int, error_bound: float) -> str:
    """The family for ``dim`` unknowns: bounded-error when ``error_bound > 0``."""
    return model_for(error_bound).family(dim)


def family_parameters(
    positions: NDArray[np.float64], ranges: NDArray[np.float64], error_bound: float
) -> NDArray[np.float64]:
    """The ``(N, p)`` parameter rows of :func:`family_name` ``(dim, error_bound)``.

    ``(p_1, ..., p_n, r)`` for the equality model, ``(p_1, ..., p_n, r, e, r_lo)``
    with ``r_lo = max(r - e, 0)`` for the bounded-error model, ``r - e`` rounded
    down so that the band never excludes a distance the model allows.
    """
    return model_for(error_bound).parameters(positions, ranges)


def build_family(name: str) -> FamilyTemplate:
    """Build (once per process, without sympy) the numeric template of the family ``name``."""
    model, dim = owner_of(name)
    return model.template(dim)


def family_specs() -> list[ConstraintFamilySpec]:
    """The records the plugin registers (building nothing yet)."""
    from sosbox.plugin_api import ConstraintFamilySpec

    specs = []
    for name in FAMILY_NAMES:
        model, dim = owner_of(name)
        specs.append(ConstraintFamilySpec(name, partial(build_family, name), model.describe(dim)))
    return specs
