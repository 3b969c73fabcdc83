"""Search cases for the subtree tests, rebuilt by name in worker processes.

A worker gets a case's name and a piece, and rebuilds the family and the
data here (cached per process), so each task ships only the piece.  A module
of its own so that a spawned worker imports it by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import sympy
from numpy.typing import NDArray
from suite_support import bounded_range_family

import sosbox.api as api
from sosbox import ConstraintFamily, SearchResult
from sosbox.engine.subtree import SubtreePiece

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Case:
    """One search: a family, its parameters, the initial box, the settings and the truth."""

    family: ConstraintFamily
    theta: FloatArray
    box: tuple[list[float], list[float]]
    settings: dict[str, Any]
    truth: FloatArray


def _band(
    name: str, unknowns: tuple[sympy.Symbol, ...], params: tuple[sympy.Symbol, ...], g: Any
) -> ConstraintFamily:
    """``|g - c| <= e`` as two inequalities; ``c``, ``e`` the last two parameters."""
    c, e = params[-2:]
    return ConstraintFamily(name, unknowns, params, [(c + e - g, "ge"), (g - c + e, "ge")])


def _outliers(rng: np.random.Generator, values: FloatArray, count: int, high: float) -> FloatArray:
    out = values.copy()
    out[:count] = rng.uniform(0.0, high, count)
    return out


@cache
def case(name: str) -> Case:
    """The case called ``name`` (see :data:`CASES`), built from a fixed seed."""
    rng = np.random.default_rng(20261215)
    x, y, z, s = sympy.symbols("x y z s")
    if name == "range2d-outliers":
        # The core suite's bounded-error range family; 10 % of the ranges are outliers.
        truth = np.array([1.3, -2.1])
        robots = rng.uniform(-10.0, 10.0, (80, 2))
        r = np.linalg.norm(robots - truth, axis=1) + rng.uniform(-0.2, 0.2, 80)
        theta = np.column_stack([robots, _outliers(rng, r, 8, 15.0), np.full(80, 0.25)])
        box = ([-10.0, -10.0], [10.0, 10.0])
        settings = {"outlier_fraction": 0.1, "min_size": 1e-5}
        return Case(bounded_range_family(), theta, box, settings, truth)
    if name == "range3d":
        # Squared ranges within a band, 10 % outliers.
        px, py, pz, c, e = sympy.symbols("px py pz c e")
        g = (x - px) ** 2 + (y - py) ** 2 + (z - pz) ** 2
        family = _band("test-squared-range3d", (x, y, z), (px, py, pz, c, e), g)
        truth = np.array([1.0, 2.0, -0.5])
        robots = rng.uniform(-10.0, 10.0, (40, 3))
        r2 = np.sum((robots - truth) ** 2, axis=1)
        theta = np.column_stack([robots, _outliers(rng, r2, 4, 200.0), np.full(40, 2.0)])
        box = ([-8.0] * 3, [8.0] * 3)
        return Case(family, theta, box, {"outlier_fraction": 0.1, "min_size": 1e-5}, truth)
    if name == "scale":
        # Ranges read with an unknown scale s: |x - p| in [s r - e, s r + e], unknowns (x, y, s).
        px, py, r, e = sympy.symbols("px py r e")
        d2 = (x - px) ** 2 + (y - py) ** 2
        family = ConstraintFamily(
            "test-scaled-range2d",
            (x, y, s),
            (px, py, r, e),
            [((s * r + e) ** 2 - d2, "ge"), (d2 - (s * r - e) ** 2, "ge")],
        )
        truth = np.array([1.0, -1.0, 1.03])
        robots = rng.uniform(-10.0, 10.0, (40, 2))
        r = np.linalg.norm(robots - truth[:2], axis=1) / truth[2]
        theta = np.column_stack([robots, _outliers(rng, r, 4, 15.0), np.full(40, 0.1)])
        box = ([-8.0, -8.0, 0.9], [8.0, 8.0, 1.1])
        return Case(family, theta, box, {"outlier_fraction": 0.1, "min_size": 1e-4}, truth)
    if name == "quadratic":
        # A generic quadratic with a cross term (not separable: an SDP backend decides).
        p, q, c, e = sympy.symbols("p q c e")
        g = x * y + p * x + q * y + x**2 / 4
        family = _band("test-hyperbola-band", (x, y), (p, q, c, e), g)
        truth = np.array([0.7, -1.2])
        pq = rng.uniform(-3.0, 3.0, (30, 2))
        values = truth[0] * truth[1] + pq @ truth + truth[0] ** 2 / 4
        values[:3] += rng.uniform(1.0, 2.0, 3)
        theta = np.column_stack([pq, values, np.full(30, 0.1)])
        box = ([-4.0, -4.0], [4.0, 4.0])
        return Case(family, theta, box, {"outlier_fraction": 0.1, "min_size": 1e-6}, truth)
    raise KeyError(name)


#: The cases of the subtree tests.
CASES = ("range2d-outliers", "range3d", "scale", "quadratic")


def serial(name: str, **overrides: Any) -> SearchResult:
    """The serial search of case ``name``."""
    c = case(name)
    return api.search(c.family, c.theta, c.box, **{**c.settings, **overrides})


def search_piece(name: str, piece: SubtreePiece, overrides: dict[str, Any]) -> SearchResult:
    """Search ``piece`` of case ``name`` (in whatever process runs this)."""
    c = case(name)
    return api.search_piece(piece, c.family, c.theta, **{**c.settings, **overrides})
